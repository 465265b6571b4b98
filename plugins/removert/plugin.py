"""Registers Removert (native, offline) through the method hook. docs/methods/removert.md has the details."""

from __future__ import annotations

from dynbench import hookimpl
from dynbench.harness.methods import MethodSpec, Parameter, native_command

# Defaults: what the DynamicMap benchmark's build (Kin-Zhang/removert eb10a37, run with
# config/params_kitti.yaml) does. It reads only sequence_vfov, sequence_hfov and
# remove_resolution_list from the file, so the file's downsample_voxel_size 0.01 and keyframe_gap 5
# are not applied: no downsampling and every scan. 6 tunable parameters (Table II); the switches
# for the build's quirks and the original paper's revert stage are not counted.
PARAMETERS = (
    Parameter("sequence_vfov", "float", 50.0, "vertical field of view [deg] of the range images, centred on the horizon", range=(1.0, 180.0)),
    Parameter("sequence_hfov", "float", 360.0, "horizontal field of view [deg] of the range images", range=(1.0, 360.0)),
    Parameter("remove_resolution_list", "float_list", (2.5, 2.2, 2.0), "range-image resolutions [pixels/deg] compared, finest first", range=(0.01, 100.0)),
    Parameter("downsample_voxel_size", "float", 0.0, "voxel size [m] of the prior map before projection (0: none, as the build; its yaml's 0.01 is never read)", range=(0.0, 10.0)),
    Parameter("dynamic_threshold_ratio", "float", 0.05, "a map point whose range differs from the scan's by more than this x range is removed", range=(0.0, 10.0)),
    Parameter("keyframe_gap", "int", 1, "every this-th scan is compared with the map (the build: every scan)", range=(1, 100000)),
    Parameter("pose_rotation", "bool", False, "project in the sensor frame (full pose); the build uses only the pose's translation", tunable=False),
    Parameter("signed_difference", "bool", False, "remove only map points nearer than the scan (seed paper eq. 1); the build uses |scan - map|", tunable=False),
    Parameter("revert", "bool", False, "run the original paper's revert stage (off in the benchmark)", tunable=False),
    Parameter("revert_resolution_list", "float_list", (1.0, 0.9), "revert-stage resolutions [pixels/deg]", range=(0.01, 100.0), tunable=False),
)

#: The benchmark's per-dataset configurations (Kin-Zhang/removert config/params_kitti.yaml and
#: params_av.yaml, as far as the build reads them), then the corrections of the build's quirks
#: (docs/methods/removert.md has their measured effect).
PRESETS = {
    "kitti": {"sequence_vfov": 50.0, "sequence_hfov": 360.0, "remove_resolution_list": (2.5, 2.2, 2.0)},
    "av2": {"sequence_vfov": 50.0, "sequence_hfov": 360.0, "remove_resolution_list": (2.5, 1.5), "downsample_voxel_size": 0.0},
    # The full sensor pose (rows follow a pitched or rolled sensor's beams).
    "full_pose": {"pose_rotation": True},
    # Seed paper eq. (1): only map points the scan sees through.
    "signed": {"signed_difference": True},
    # The yaml's map downsampling, which the build never applies.
    "downsample": {"downsample_voxel_size": 0.01},
    "corrected": {"pose_rotation": True, "signed_difference": True},
    # Section III.A of the original paper: remove, then revert.
    "remove_then_revert": {"revert": True},
}

REMOVERT = MethodSpec(
    name="removert",
    version="2",
    description="Removert (Kim and Kim 2020): multi-resolution range images; map points the scan sees through are removed.",
    command=native_command("dynbench_removert"),
    parameters=PARAMETERS,
    offline=True,
    output="cleaned_map",
    presets=PRESETS,
)


@hookimpl
def register_methods(register) -> None:
    register(REMOVERT)
