"""Simulating a preset: cast every sweep, turn hits into returns and label each point exactly."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from dynbench.datasets.sequence import Sequence
from dynbench.datasets.simulator import detmath, pose_noise
from dynbench.datasets.simulator.presets import DURATION_S, Preset, get_preset
from dynbench.datasets.simulator.raycast import SceneCaster
from dynbench.datasets.simulator.returns import measure
from dynbench.datasets.simulator.scene import Scene
from dynbench.datasets.simulator.sensors import SensorMount
from dynbench.datasets.simulator.version import GENERATOR_VERSION

POINT_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4")])
#: Scene time 0 on the sequence clock (an arbitrary, fixed epoch: never "now").
EPOCH_S = 1_000_000_000.0


def _rng(seed: int, preset: str, *stream: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(preset.encode()), *stream]))


def build_scene(preset: str | Preset, seed: int = 0) -> Scene:
    """The scene of a preset and seed, as the simulator casts it (for tests and exports)."""
    p = get_preset(preset) if isinstance(preset, str) else preset
    return p.build(_rng(seed, p.name, 0))


def sweep_times(preset: Preset, scale: str, frames: int | None, duration_s: float | None = None) -> np.ndarray:
    """Scene time of each sweep: ``frames`` sweeps spread evenly over the first ``duration_s``
    seconds (default: the preset's whole span). ``frames=30, duration_s=2.9`` is 30 consecutive
    sweeps at 10 Hz, like a 30-frame excerpt of a real drive. A scale with a sweep period and no
    ``duration_s`` takes its sweeps that far apart from time 0 instead (``frames`` of them)."""
    sampling = preset.sampling(scale)
    n = frames if frames is not None else sampling.frames
    if n < 1:
        raise ValueError("frames must be at least 1")
    if duration_s is None and sampling.period_s is not None:
        span = sampling.period_s * (n - 1)
        if span > DURATION_S:
            raise ValueError(f"{n} sweeps {sampling.period_s:g} s apart span {span:g} s, more than the preset's {DURATION_S:g} s")
        return sampling.period_s * np.arange(n, dtype=np.float64)
    span = DURATION_S if duration_s is None else float(duration_s)
    if not 0.0 <= span <= DURATION_S:
        raise ValueError(f"duration must be in [0, {DURATION_S:g}] s, got {duration_s}")
    return np.linspace(0.0, span, n) if n > 1 else np.zeros(1)


@dataclass
class Simulation:
    """A simulated sequence plus what exports and tests need to know about how it was made."""

    sequence: Sequence
    scene: Scene
    preset: Preset
    times: np.ndarray  # scene time of each sweep (s); frame i was taken at times[sweep[i]]
    sweep: np.ndarray  # sweep index of each frame (frames of one rig sweep share it)
    mounts: list[SensorMount]  # the sensor of each frame
    true_sensor_poses: list[np.ndarray]  # world-from-sensor 4x4 (exact) per frame
    true_vehicle_poses: list[np.ndarray]  # world-from-vehicle 4x4 (exact) per frame
    beams: list[np.ndarray] = field(default_factory=list)  # laser index of each point, per frame
    below_ground: list[np.ndarray] = field(default_factory=list)  # spurious-return flag per point
    materials: list[np.ndarray] = field(default_factory=list)  # material id of each point, per frame


def simulate(
    preset: str,
    seed: int = 0,
    scale: str = "default",
    frames: int | None = None,
    pose_noise_profile: str = "none",
    progress: Callable[[int], None] | None = None,
    duration_s: float | None = None,
) -> Simulation:
    """Generate a preset's sequence; ``progress(n)`` is called after each of the ``n`` frames."""
    p = get_preset(preset)
    sampling = p.sampling(scale)
    noise_profile = pose_noise.PROFILES[pose_noise_profile]
    scene = build_scene(p, seed)
    times = sweep_times(p, scale, frames, duration_s)
    caster = SceneCaster(scene.static)
    t0, t1 = float(times[0]), float(times[-1])
    dynamic_actor = np.array([a.path.moves_ever(t0, t1) for a in scene.actors], dtype=bool)
    errors = pose_noise.error_transforms(noise_profile, times, _rng(seed, p.name, 1))
    max_range = max(m.model.max_range for m in p.rig)

    out_frames, poses, stems, stamps, sensor_names = [], [], [], [], []
    labels, actor_ids, moving_now, beams_all, below_all, mats_all = [], [], [], [], [], []
    sweeps, mounts, true_sensor, true_vehicle = [], [], [], []
    for k, t in enumerate(times):
        vehicle = scene.ego_pose(float(t))
        # Only actors that can be in range are cast (the BVH build is per sweep).
        near = [i for i, a in enumerate(scene.actors)
                if detmath.hypot(*(np.array(a.path.planar_pose(float(t))[:2]) - vehicle[:2, 3])) < max_range + 15.0]
        meshes_now = [scene.actors[i].mesh_at(float(t), scene.ground_height) for i in near]
        moving = np.array([a.path.is_moving(float(t)) for a in scene.actors], dtype=bool)
        for s, mount in enumerate(p.rig):
            rng = _rng(seed, p.name, 2, k, s)
            world_from_sensor = detmath.matmul(vehicle, mount.vehicle_from_sensor)
            dirs_s, beam = mount.model.directions(sampling.azimuth_thinning, float(rng.random()))
            dirs_w = detmath.matmul(dirs_s, world_from_sensor[:3, :3].T)
            hits = caster.cast(world_from_sensor[:3, 3], dirs_w, meshes_now)
            ret = measure(hits, dirs_w, mount.model, rng, p.underground_share)
            keep = ret.keep
            local = dirs_s[keep] * ret.range[keep, None]  # the sensor's own measurement
            estimated = detmath.matmul(errors[k], world_from_sensor)  # the pose a SLAM package would report
            world = detmath.apply(estimated, local)
            frame = np.empty(len(local), POINT_DTYPE)
            frame["x"], frame["y"], frame["z"] = world[:, 0], world[:, 1], world[:, 2]
            frame["intensity"] = ret.intensity[keep]
            hit_actor = hits.actor[keep]
            actor_index = np.array(near + [-1], dtype=np.int64)[np.where(hit_actor >= 0, hit_actor, len(near))]
            ids = np.array([a.actor_id for a in scene.actors] + [-1], dtype=np.int32)
            out_frames.append(frame)
            poses.append(detmath.pose_vector(estimated))
            stems.append(f"{len(stems):06d}")
            stamps.append(EPOCH_S + float(t))
            sensor_names.append(mount.name)
            labels.append(np.append(dynamic_actor, False)[actor_index].astype(np.uint8))
            actor_ids.append(ids[actor_index])
            moving_now.append(np.append(moving, False)[actor_index].astype(np.uint8))
            beams_all.append(beam[keep].astype(np.uint8))
            below_all.append(ret.below_ground[keep])
            mats_all.append(hits.material[keep])
            sweeps.append(k)
            mounts.append(mount)
            true_sensor.append(world_from_sensor)
            true_vehicle.append(vehicle)
        if progress is not None:
            progress(1)

    models = {m.name: m.model.name for m in p.rig}
    seq = Sequence(
        frames=out_frames,
        poses=np.array(poses, dtype=np.float64),
        stems=stems,
        timestamps=np.array(stamps, dtype=np.float64),
        sensors=sensor_names,
        labels=np.concatenate(labels),
        point_annotations={"actor_id": np.concatenate(actor_ids), "moving_now": np.concatenate(moving_now)},
        has_raw_map=True,
        metadata={
            "source": "dynbench simulator",
            "preset": p.name,
            "description": p.description,
            "seed": int(seed),
            "scale": scale,
            "frames_per_sensor": int(len(times)),
            "generator_version": GENERATOR_VERSION,
            "licence": "CC0-1.0",
            "sensor_model": ", ".join(f"{k}: {v}" for k, v in models.items()),
            "sensors": list(models),
            "azimuth_step_deg": [round(m.model.azimuth_step_deg * sampling.azimuth_thinning, 6) for m in p.rig],
            "pose_noise": noise_profile.name,
            "dynamic_definition": "1 = the point hits an actor that moves at some time during the sequence",
        },
    )
    if duration_s is not None:  # only then: the default sequences' metadata stays as it was
        seq.metadata["duration_s"] = float(duration_s)
    elif sampling.period_s is not None:
        seq.metadata["sweep_period_s"] = float(sampling.period_s)
    return Simulation(seq, scene, p, times, np.array(sweeps), mounts, true_sensor, true_vehicle, beams_all, below_all, mats_all)


def generate_sequence(preset: str, seed: int = 0, scale: str = "default", frames: int | None = None,
                      pose_noise_profile: str = "none", duration_s: float | None = None) -> Sequence:
    """The in-memory :class:`Sequence` of a preset (see :func:`simulate` for the details)."""
    return simulate(preset, seed, scale, frames, pose_noise_profile, duration_s=duration_s).sequence
