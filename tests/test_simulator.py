"""The simulator's data, checked from the data: sensor geometry, exact labels, dynamic shares,
the seed paper's failure cases, determinism and pose noise."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest

from dynbench.datasets.io import write_sequence
from dynbench.datasets import transforms
from dynbench.datasets.simulator.generate import simulate
from dynbench.datasets.simulator.materials import material_id
from dynbench.datasets.simulator.meshes import Mesh, merge

NOISE_BOUND = 0.07  # 3-sigma clipped range noise (6 cm) + range quantisation + float32


@pytest.fixture(scope="module")
def urban():
    return simulate("kitti-urban", 0)


@pytest.fixture(scope="module")
def indoor():
    return simulate("semi-indoor", 0)


@pytest.fixture(scope="module")
def av2():
    return simulate("av2-city", 0, frames=3)


def _sensor_frame_points(sim, i: int) -> np.ndarray:
    f = sim.sequence.frames[i]
    world = np.stack([f["x"], f["y"], f["z"]], axis=1)
    return transforms.apply(transforms.invert(transforms.pose_matrix(sim.sequence.poses[i])), world)


def _elevation_clusters(sim, frames) -> np.ndarray:
    """Centres of the distinct beam elevations (deg) found in the points themselves."""
    el = np.concatenate([np.degrees(np.arctan2(p[:, 2], np.hypot(p[:, 0], p[:, 1]))) for p in (_sensor_frame_points(sim, i) for i in frames)])
    el = np.sort(el)
    cuts = np.flatnonzero(np.diff(el) > 0.1) + 1
    return np.array([g.mean() for g in np.split(el, cuts)])


def _ranges(sim, i: int) -> np.ndarray:
    return np.linalg.norm(_sensor_frame_points(sim, i), axis=1)


def _folder_digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


# --- determinism ---------------------------------------------------------------------------------

@pytest.mark.parametrize("encoding", ["pcd", "parquet"])
def test_same_seed_gives_byte_identical_files_and_another_seed_another_scene(tmp_path, encoding):
    a = write_sequence(simulate("kitti-urban", 3, frames=3).sequence, tmp_path / "a", encoding=encoding)
    b = write_sequence(simulate("kitti-urban", 3, frames=3).sequence, tmp_path / "b", encoding=encoding)
    c = write_sequence(simulate("kitti-urban", 4, frames=3).sequence, tmp_path / "c", encoding=encoding)
    da, db, dc = _folder_digest(a), _folder_digest(b), _folder_digest(c)
    assert len(da) >= 4 and da == db
    assert set(da) == set(dc) and all(da[k] != dc[k] for k in da if k.endswith((".pcd", "frames.parquet")))


def test_another_seed_moves_the_scenery():
    a, b = simulate("kitti-urban", 0, frames=1), simulate("kitti-urban", 1, frames=1)
    assert not np.array_equal(a.scene.static.vertices.shape, b.scene.static.vertices.shape) or \
        not np.allclose(a.scene.static.vertices, b.scene.static.vertices)


# --- sensor geometry, from the points -----------------------------------------------------------

def test_hdl64e_geometry(urban):
    beams = _elevation_clusters(urban, range(urban.sequence.num_frames))
    assert len(beams) == 64
    assert beams.max() == pytest.approx(2.0, abs=0.05) and beams.min() == pytest.approx(-24.8, abs=0.05)
    assert np.all(np.diff(beams[32:]) < 0.4)  # the upper block is the dense one (1/3 deg)
    # default scale keeps the real geometry: the 0.1728 deg step -> 2083 columns x 64 beams per scan
    rays = 64 * round(360 / 0.1728)
    assert urban.sequence.metadata["azimuth_step_deg"] == [0.1728]
    counts = np.array([len(f) for f in urban.sequence.frames])
    assert np.all(counts <= rays) and np.all(counts > 0.85 * rays)
    r = np.concatenate([_ranges(urban, i) for i in range(urban.sequence.num_frames)])
    assert r.max() <= 120.0 + NOISE_BOUND and r.max() > 100.0 and r.min() >= 0.9 - NOISE_BOUND


def test_quick_scale_thins_the_azimuth_only():
    quick = simulate("kitti-urban", 0, scale="quick", frames=1)
    assert quick.sequence.metadata["azimuth_step_deg"] == [0.864]
    assert 64 * 417 >= len(quick.sequence.frames[0]) > 0.85 * 64 * 417


def test_full_scale_scan_is_kitti_sized():
    sim = simulate("kitti-urban", 0, scale="full", frames=1)
    n = len(sim.sequence.frames[0])
    assert 64 * 2083 >= n > 110_000  # KITTI's HDL-64E scans hold about 120 k points
    assert sim.sequence.metadata["azimuth_step_deg"] == [0.1728]


def test_vlp16_geometry(indoor):
    beams = _elevation_clusters(indoor, range(indoor.sequence.num_frames))
    assert len(beams) == 16
    np.testing.assert_allclose(beams, np.arange(-15, 16, 2), atol=0.02)
    assert max(_ranges(indoor, i).max() for i in range(indoor.sequence.num_frames)) <= 100.0 + NOISE_BOUND


def test_two_vlp32c_rig_has_two_origins(av2):
    seq = av2.sequence
    assert seq.sensors[:2] == ["up_lidar", "down_lidar"] and seq.num_frames == 6
    up, down = seq.poses[0::2, :3], seq.poses[1::2, :3]
    np.testing.assert_allclose(np.linalg.norm(up - down, axis=1), 0.2, atol=1e-6)  # stacked 20 cm apart
    for first in (0, 1):
        beams = _elevation_clusters(av2, range(first, seq.num_frames, 2))
        assert len(beams) >= 30  # 32 lasers; the two closest (0.333 deg apart near +-25) may merge
        assert beams.max() == pytest.approx(15.0, abs=0.1) and beams.min() == pytest.approx(-25.0, abs=0.1)
    # in the vehicle frame the inverted lower sensor looks up to +25 deg
    assert not np.allclose(seq.poses[0, 3:], seq.poses[1, 3:])


def test_livox_pattern_is_non_repetitive():
    sim = simulate("mid360-semi-indoor", 0, frames=2)
    a, b = _sensor_frame_points(sim, 0), _sensor_frame_points(sim, 1)
    el = np.degrees(np.arctan2(a[:, 2], np.hypot(a[:, 0], a[:, 1])))
    assert el.min() >= -7.01 and el.max() <= 52.01 and len(a) <= 20000
    # directions of two sweeps share (almost) nothing: the pattern does not repeat
    da = np.round(a / np.linalg.norm(a, axis=1, keepdims=True), 3)
    db = np.round(b / np.linalg.norm(b, axis=1, keepdims=True), 3)
    common = len(set(map(tuple, da)) & set(map(tuple, db)))
    assert common < 0.05 * len(da)


# --- labels are exact ----------------------------------------------------------------------------

def _range_along_rays(mesh: Mesh, origin: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(measured range, range at which the ray from ``origin`` through each point meets ``mesh``)."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    ray = points - origin
    dist = np.linalg.norm(ray, axis=1)
    rays = np.concatenate([np.broadcast_to(origin, ray.shape), ray / dist[:, None]], axis=1).astype(np.float32)
    return dist, scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()


def _all_but_grazing(ok: np.ndarray) -> bool:
    """All true but for a few rays: a point's float32 coordinates move the re-cast ray by ~1e-6 m,
    which can put a ray that grazes an edge within that distance on the other side of it."""
    return int((~ok).sum()) <= 2 + len(ok) // 10_000


@pytest.mark.parametrize("fixture", ["urban", "indoor"])
def test_labels_match_the_meshes(fixture, request):
    """Re-cast each point's own ray: a dynamic point lies on its actor's surface (and nothing
    static is in front of it), a static point on the static geometry (or is a spurious return
    below the ground surface)."""
    sim = request.getfixturevalue(fixture)
    seq, scene = sim.sequence, sim.scene
    offsets = seq.frame_offsets()
    by_id = {a.actor_id: a for a in scene.actors}
    checked_dynamic = 0
    for i in range(0, seq.num_frames, 3):
        f = seq.frames[i]
        xyz = np.stack([f["x"], f["y"], f["z"]], axis=1).astype(np.float64)
        origin = seq.poses[i, :3]
        label = seq.labels[offsets[i]:offsets[i + 1]]
        actor = seq.point_annotations["actor_id"][offsets[i]:offsets[i + 1]]
        t = float(sim.times[sim.sweep[i]])
        np.testing.assert_array_equal(label == 1, actor >= 0)  # every actor moves at some time
        for aid in np.unique(actor[actor >= 0]):
            pts = xyz[actor == aid]
            measured, on_actor = _range_along_rays(by_id[int(aid)].mesh_at(t, scene.ground_height), origin, pts)
            assert _all_but_grazing(np.abs(measured - on_actor) < NOISE_BOUND)
            _, on_static = _range_along_rays(scene.static, origin, pts)
            assert _all_but_grazing(on_static > on_actor)  # the actor is the nearest surface
            checked_dynamic += len(pts)
        static = xyz[label == 0]
        measured, on_static = _range_along_rays(scene.static, origin, static)
        below = static[:, 2] < scene.ground_height(static[:, 0], static[:, 1]) - 0.02
        assert _all_but_grazing((np.abs(measured - on_static) < NOISE_BOUND) | below)
        assert (~below).sum() > 0.99 * len(static)
    assert checked_dynamic > 100


def test_parked_cars_are_static_and_moving_now_implies_dynamic(urban):
    mats = np.concatenate(urban.materials)
    parked = mats == material_id("parked_car")
    assert parked.sum() > 1000 and np.all(urban.sequence.labels[parked] == 0)
    moving_now = urban.sequence.point_annotations["moving_now"]
    assert np.all(urban.sequence.labels[moving_now == 1] == 1)


@pytest.mark.parametrize(
    "preset, low, high",
    [("kitti-urban", 0.3, 2.0), ("kitti-highway", 0.3, 4.0), ("av2-city", 3.0, 9.0), ("semi-indoor", 1.0, 3.5)],
)
def test_dynamic_share_is_in_a_realistic_band(preset, low, high):
    share = 100.0 * float(simulate(preset, 0).sequence.labels.mean())
    assert low <= share <= high


# --- the failure cases are in the data ---------------------------------------------------------

def test_points_below_the_ground_surface(urban):
    xyz = urban.sequence.xyz().astype(np.float64)
    depth = urban.scene.ground_height(xyz[:, 0], xyz[:, 1]) - xyz[:, 2]
    share = float(np.mean(depth > 0.1))
    assert 0.0005 < share < 0.01
    assert np.all(urban.sequence.labels[depth > 0.1] == 0)  # noise, not a moving object


def test_far_ground_is_hit_at_grazing_angles():
    sim = simulate("failure-sloped-ground", 0, frames=4)
    grazing = 0
    for i, f in enumerate(sim.sequence.frames):
        xyz = np.stack([f["x"], f["y"], f["z"]], axis=1).astype(np.float64)
        origin = sim.sequence.poses[i, :3]
        on_ground = np.abs(xyz[:, 2] - sim.scene.ground_height(xyz[:, 0], xyz[:, 1])) < 0.1
        dist = np.hypot(xyz[:, 0] - origin[0], xyz[:, 1] - origin[1])
        # angle between the ray and the local ground (slope from the height field)
        ray = (xyz - origin) / np.linalg.norm(xyz - origin, axis=1, keepdims=True)
        eps = 0.5
        h = sim.scene.ground_height
        gx = (h(xyz[:, 0] + eps, xyz[:, 1]) - h(xyz[:, 0] - eps, xyz[:, 1])) / (2 * eps)
        gy = (h(xyz[:, 0], xyz[:, 1] + eps) - h(xyz[:, 0], xyz[:, 1] - eps)) / (2 * eps)
        normal = np.stack([-gx, -gy, np.ones_like(gx)], axis=1)
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        angle = np.degrees(np.arcsin(np.abs(np.einsum("ij,ij->i", ray, normal))))
        grazing += int(np.sum(on_ground & (dist > 40) & (angle < 3.0)))
    assert grazing > 2000


def test_dynamic_points_with_nothing_behind_them():
    sim = simulate("failure-open-sky", 0, frames=4)
    seq = sim.sequence
    static = o3d.t.geometry.RaycastingScene()
    static.add_triangles(o3d.core.Tensor(sim.scene.static.vertices.astype(np.float32)), o3d.core.Tensor(sim.scene.static.triangles.astype(np.uint32)))
    dyn = seq.xyz()[seq.labels == 1].astype(np.float64)
    never_cleared = np.ones(len(dyn), bool)
    for origin in seq.poses[:, :3]:
        ray = dyn - origin
        dist = np.linalg.norm(ray, axis=1)
        rays = np.concatenate([origin + 0 * ray, ray / dist[:, None]], axis=1).astype(np.float32)
        t = static.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        # a ray through the point that ends on something behind it (within range) would clear it
        never_cleared &= ~((t > dist + 0.2) & (t < 120.0))
    assert never_cleared.mean() > 0.1 and never_cleared.sum() > 500


def test_pedestrians_walk_under_tree_canopies():
    sim = simulate("failure-tree-pedestrians", 0, frames=4)
    seq = sim.sequence
    mats = np.concatenate(sim.materials)
    xyz = seq.xyz()
    canopy = xyz[(mats == material_id("vegetation")) & (xyz[:, 2] > 2.0)]
    people = xyz[seq.labels == 1]
    from scipy.spatial import cKDTree

    d, _ = cKDTree(canopy[:, :2]).query(people[:, :2])
    assert np.sum(d < 0.5) > 200  # dynamic points with canopy directly above them


def test_large_truck_is_taller_than_a_height_cap():
    sim = simulate("failure-large-truck", 0)
    xyz = sim.sequence.xyz()[sim.sequence.labels == 1].astype(np.float64)
    height = xyz[:, 2] - sim.scene.ground_height(xyz[:, 0], xyz[:, 1])
    # well above the sensor (1.73 m) and any car: what a height cap around 2.5 m leaves behind
    assert np.sum(height > 2.5) > 200 and np.sum(height > 3.0) > 30


def test_people_stand_still_a_long_time_then_leave(indoor):
    seq = indoor.sequence
    offsets = seq.frame_offsets()
    actor, moving = seq.point_annotations["actor_id"], seq.point_annotations["moving_now"]
    found = 0
    for aid in np.unique(actor[actor >= 0]):
        still = [i for i in range(seq.num_frames) if np.any((actor[offsets[i]:offsets[i + 1]] == aid) & (moving[offsets[i]:offsets[i + 1]] == 0))]
        walks = [i for i in range(seq.num_frames) if np.any((actor[offsets[i]:offsets[i + 1]] == aid) & (moving[offsets[i]:offsets[i + 1]] == 1))]
        if len(still) >= seq.num_frames // 2 and walks and min(walks) > max(still):
            found += 1
    assert found >= 2
    assert np.all(seq.labels[actor >= 0] == 1)  # dynamic in every frame, standing or not


# --- poses --------------------------------------------------------------------------------------

def test_exact_poses_and_slam_like_noise():
    exact = simulate("kitti-urban", 0, frames=4)
    noisy = simulate("kitti-urban", 0, frames=4, pose_noise_profile="slam")
    true = np.array([m[:3, 3] for m in exact.true_sensor_poses])
    np.testing.assert_allclose(exact.sequence.poses[:, :3], true, atol=1e-9)
    err = np.linalg.norm(noisy.sequence.poses[:, :3] - true, axis=1)
    assert np.all(err > 0) and err.max() < 0.5
    np.testing.assert_array_equal(exact.sequence.labels, noisy.sequence.labels)
    assert not np.allclose(exact.sequence.xyz(), noisy.sequence.xyz())
    assert noisy.sequence.metadata["pose_noise"] == "slam"


# --- how a scale picks its sweep times -----------------------------------------------------------

def test_kitti_highway_default_is_consecutive_10hz_sweeps_and_others_spread_over_the_span():
    from dynbench.datasets.simulator.generate import sweep_times
    from dynbench.datasets.simulator.presets import DURATION_S, get_preset

    highway, urban = get_preset("kitti-highway"), get_preset("kitti-urban")
    np.testing.assert_allclose(sweep_times(highway, "default", None), 0.1 * np.arange(12))
    np.testing.assert_allclose(sweep_times(highway, "default", 30), 0.1 * np.arange(30))  # same rate
    np.testing.assert_allclose(sweep_times(highway, "default", 5, 14.0), np.linspace(0, 14.0, 5))  # --duration wins
    np.testing.assert_allclose(sweep_times(highway, "quick", None), np.linspace(0, DURATION_S, 12))
    np.testing.assert_allclose(sweep_times(urban, "default", None), np.linspace(0, DURATION_S, 24))
    with pytest.raises(ValueError, match="span 15"):
        sweep_times(highway, "default", 151)


def test_kitti_highway_ground_falls_2_5_percent_from_the_central_strip():
    from dynbench.datasets.simulator.generate import build_scene

    scene = build_scene("kitti-highway", 0)
    y = np.array([0.0, 2.0, -5.25, 8.0, -14.0, 30.0])
    z = scene.ground_height(np.zeros_like(y), y)
    np.testing.assert_allclose(z, [0.0, 0.0, -0.08125, -0.15, -0.3, -0.3], atol=1e-12)
