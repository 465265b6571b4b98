"""Octomap, Octomap w G, Octomap w GF: the installed binaries on crafted scenes with a known answer
(real PCD files, real subprocesses), their parameter specs, and their errors."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pypcd4
import pytest

from dynbench.datasets.io import write_sequence
from dynbench.datasets.sequence import Sequence
from dynbench.harness.native import native_bin_dir
from dynbench.plugins.octomap.plugin import METHODS

BINARIES = {"octomap": "dynbench_octomap", "octomap_g": "dynbench_octomap_g", "octomap_gf": "dynbench_octomap_gf"}
SENSOR_HEIGHT = 1.73


def binary(method: str) -> Path:
    bin_dir = native_bin_dir()
    path = bin_dir / BINARIES[method] if bin_dir else None
    if path is None or not path.is_file():
        pytest.fail(f"{BINARIES[method]} is not installed (bin dir: {bin_dir}); run `pip install -e .`")
    return path


def frame(points: np.ndarray) -> np.ndarray:
    out = np.zeros(len(points), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4")])
    out["x"], out["y"], out["z"] = points.T
    return out


def write(tmp_path: Path, scans: list[np.ndarray], origins: list[tuple[float, float, float]]) -> Path:
    poses = np.array([[*o, 1.0, 0.0, 0.0, 0.0] for o in origins])
    seq = Sequence(frames=[frame(s) for s in scans], poses=poses, stems=[f"{i:06d}" for i in range(len(scans))])
    return write_sequence(seq, tmp_path / "seq", encoding="pcd")


def run(method: str, seq: Path, out: Path, params: str = "", expect_ok: bool = True) -> subprocess.CompletedProcess:
    params_file = out.parent / f"{out.name}.toml"
    params_file.write_text(params)
    result = subprocess.run([str(binary(method)), str(seq), str(params_file), str(out)],
                            capture_output=True, text=True, timeout=120)
    if expect_ok:
        assert result.returncode == 0, result.stderr
    return result


def labels_of(out: Path) -> np.ndarray:
    return np.fromfile(out / "labels.bin", dtype=np.uint8)


def grid(x: float, ys: np.ndarray, zs: np.ndarray) -> np.ndarray:
    yy, zz = np.meshgrid(ys, zs)
    return np.stack([np.full(yy.size, x), yy.ravel(), zz.ravel()], axis=1)


def ground_patch(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    """Ground points on z = 0 around the origin, denser near the sensor (as a spinning LiDAR sees it)."""
    r = 3.0 + (radius - 3.0) * rng.random(n) ** 2
    a = rng.uniform(-np.pi, np.pi, n)
    return np.stack([r * np.cos(a), r * np.sin(a), rng.normal(0, 0.005, n)], axis=1)


def sor_keep(points: np.ndarray, k: int = 50, multiplier: float = 1.0) -> np.ndarray:
    """Statistical outlier removal as PCL defines it, with scipy."""
    from scipy.spatial import cKDTree  # noqa: PLC0415

    distances, _ = cKDTree(points).query(points, k=k + 1)
    mean = distances[:, 1:].mean(axis=1)
    return mean <= mean.mean() + multiplier * mean.std(ddof=1)


CELL = np.arange(-1.0, 1.0, 0.1) + 0.05  # voxel centres at 0.1 m


@pytest.mark.parametrize("method", list(BINARIES))
def test_a_box_seen_through_later_is_removed_the_wall_kept(method, tmp_path):
    """Frame 0: a box face at x = 5 in front of the wall at x = 10; frames 1-5: the box has moved
    away and rays through its voxels reach the wall. No ground in this scene. The box is half the
    wall's size, so that it lies inside the wall's cone of rays."""
    wall = grid(10.05, CELL, CELL + 1.0)
    half = np.arange(-0.5, 0.5, 0.1) + 0.05
    box = grid(5.05, half, half + 1.0)
    seq = write(tmp_path, [box] + [wall] * 5, [(0.0, 0.0, 1.0)] * 6)
    out = tmp_path / "out"
    run(method, seq, out)
    labels = labels_of(out)
    assert labels.shape == (len(box) + 5 * len(wall),)
    np.testing.assert_array_equal(labels[: len(box)], 1)  # every box point removed
    # Every variant keeps the whole wall: w GF's filter as published (k = 1, 50 sigma) finds every
    # grid point's nearest neighbour 0.1 m away, none above the mean.
    np.testing.assert_array_equal(labels[len(box):], 0)
    if method == "octomap_gf":
        # As configured (k = 50, 1 sigma): on a 20 x 20 grid the 50 neighbours of the points near
        # the border reach farther, and the filter drops those, exactly as PCL's definition says.
        configured = tmp_path / "configured"
        run(method, seq, configured, 'sor_parameters = "as_configured"')
        kept_wall = labels_of(configured)[len(box):] == 0
        expected = np.tile(sor_keep(wall), 5)
        np.testing.assert_array_equal(kept_wall, expected)
        assert 0.7 < expected.mean() < 1.0

    cleaned = pypcd4.PointCloud.from_path(out / "cleaned_map.pcd").numpy()
    all_points = np.concatenate([box] + [wall] * 5).astype(np.float32)
    np.testing.assert_array_equal(cleaned, all_points[labels == 0])
    timings = (out / "timings.csv").read_text().splitlines()
    assert timings[0] == "frame,seconds" and len(timings) == 7


def ground_scene(rng: np.random.Generator, frames: int = 4):
    """A car driving along x over flat ground, a wall at y = 12 on its left; each scan sees the
    ground out to 40 m, grazing there."""
    scans, origins, is_ground = [], [], []
    wall = grid(0.0, np.arange(-20, 40, 0.1) + 0.05, np.arange(0.0, 3.0, 0.1) + 0.05)[:, [1, 0, 2]]
    wall[:, 1] = 12.05
    for f in range(frames):
        x0 = 2.0 * f
        g = ground_patch(rng, 20000, 40.0)
        g[:, 0] += x0
        g = g[g[:, 1] < 12.0]
        scans.append(np.concatenate([g, wall]))
        is_ground.append(np.r_[np.ones(len(g), bool), np.zeros(len(wall), bool)])
        origins.append((x0, 0.0, SENSOR_HEIGHT))
    return scans, origins, np.concatenate(is_ground)


def test_ground_estimation_keeps_the_ground_plain_octomap_loses(tmp_path):
    scans, origins, is_ground = ground_scene(np.random.default_rng(0))
    seq = write(tmp_path, scans, origins)
    kept = {}
    for method in ("octomap", "octomap_g"):
        run(method, seq, tmp_path / method)
        kept[method] = labels_of(tmp_path / method) == 0
    # Grazing rays of later scans clear ground voxels of earlier ones: plain Octomap loses ground.
    assert kept["octomap"][is_ground].mean() < 0.95
    # w G keeps every ground point; the wall is kept by both.
    assert kept["octomap_g"][is_ground].all()
    assert kept["octomap"][~is_ground].mean() > 0.99 and kept["octomap_g"][~is_ground].mean() > 0.99


def test_noise_filter_drops_isolated_noise_before_ray_casting(tmp_path):
    rng = np.random.default_rng(1)
    scans, origins, is_ground = ground_scene(rng, frames=2)
    # Isolated returns below the ground (Fig. 2b), far from any other point.
    noise = np.stack([rng.uniform(-30, 30, 20), rng.uniform(-30, -20, 20), rng.uniform(-6, -3, 20)], axis=1)
    scans = [np.concatenate([s, noise]) for s in scans]
    is_noise = np.concatenate([np.r_[np.zeros(len(s) - len(noise), bool), np.ones(len(noise), bool)] for s in scans])
    seq = write(tmp_path, scans, origins)
    run("octomap_g", seq, tmp_path / "g", "profile = true")
    run("octomap_gf", seq, tmp_path / "gf", 'profile = true\nsor_parameters = "as_configured"')
    run("octomap_gf", seq, tmp_path / "published", "profile = true")
    g, gf, published = labels_of(tmp_path / "g"), labels_of(tmp_path / "gf"), labels_of(tmp_path / "published")
    # w G keeps the noise (each noise point is a hit nothing passes through later).
    assert (g[is_noise] == 0).all()
    # w GF with k = 50, 1.0 sigma drops it as outliers: removed, and never ray-cast.
    assert (gf[is_noise] == 1).all()
    profile = np.genfromtxt(tmp_path / "gf" / "profile.csv", delimiter=",", names=True)
    assert (profile["noise"] >= len(noise)).all()
    assert (np.genfromtxt(tmp_path / "g" / "profile.csv", delimiter=",", names=True)["noise"] == 0).all()
    # The published w GF (k = 1, 50 sigma: its parameters swapped) drops none of it here: the
    # same labels as w G.
    assert (np.genfromtxt(tmp_path / "published" / "profile.csv", delimiter=",", names=True)["noise"] == 0).all()
    np.testing.assert_array_equal(published, g)


def test_threads_and_pruning_do_not_change_the_result(tmp_path):
    scans, origins, _ = ground_scene(np.random.default_rng(2), frames=4)
    seq = write(tmp_path, scans, origins)
    results = []
    for i, params in enumerate(["threads = 1\nprune_interval = 0", "threads = 2", "threads = 3\nprune_interval = 2"]):
        run("octomap", seq, tmp_path / f"o{i}", params)
        results.append(labels_of(tmp_path / f"o{i}"))
    np.testing.assert_array_equal(results[0], results[1])
    np.testing.assert_array_equal(results[0], results[2])
    assert 0 < results[0].sum() < len(results[0])


def test_nan_points_are_removed_not_cast(tmp_path):
    wall = grid(10.05, CELL, CELL)
    scan = np.concatenate([wall, [[np.nan, 0.0, 0.0]]])
    seq = write(tmp_path, [scan], [(0.0, 0.0, 0.0)])
    run("octomap", seq, tmp_path / "out")
    labels = labels_of(tmp_path / "out")
    assert labels[-1] == 1 and (labels[:-1] == 0).all()


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ("prob_hit = 0.4", "parameter prob_hit: must be above 0.5"),
        ("clamping_min = 0.6", "parameter clamping_min: must be below 0.5"),
        ("resolution = -1.0", "parameter resolution: must be positive"),
        ("resolution = \"fine\"", "resolution"),
    ],
)
def test_bad_parameters_exit_1_naming_the_file(params, message, tmp_path):
    seq = write(tmp_path, [grid(10.05, CELL, CELL)], [(0.0, 0.0, 0.0)])
    result = run("octomap", seq, tmp_path / "out", params, expect_ok=False)
    assert result.returncode == 1
    assert result.stderr.startswith("error: ") and "out.toml" in result.stderr and message in result.stderr


def test_a_scan_whose_origin_is_outside_the_map_is_skipped(tmp_path):
    """As the published build does: a warning, and that scan's points are not in the map."""
    wall = grid(10.05, CELL, CELL)
    seq = write(tmp_path, [wall, wall], [(1e5, 0.0, 0.0), (0.0, 0.0, 0.0)])
    result = run("octomap", seq, tmp_path / "out")
    assert "000000.pcd" in result.stderr and "outside the octree" in result.stderr and "skipped" in result.stderr
    labels = labels_of(tmp_path / "out")
    assert (labels[: len(wall)] == 1).all() and (labels[len(wall):] == 0).all()


def test_specs_match_table_ii():
    counts = {spec.name: spec.tunable_parameter_count for spec in METHODS}
    assert counts == {"octomap": 5, "octomap_g": 8, "octomap_gf": 10}
    gf = {p.name: p.default for p in METHODS[2].parameters}
    assert gf["resolution"] == 0.1 and gf["prob_hit"] == 0.7 and gf["prob_miss"] == 0.4
    assert gf["clamping_min"] == 0.12 and gf["clamping_max"] == 0.97
    assert gf["ground_distance_threshold"] == 0.04 and gf["ground_angle_threshold"] == 0.15
    assert gf["ground_plane_distance"] == 0.15
    # As the published config names them (k = 50 neighbours, 1.0 standard deviations); the
    # published build swaps them when it sets up the filter, and so does the default here.
    assert gf["sor_mean_k"] == 50 and gf["sor_std_multiplier"] == 1.0
    assert gf["sor_parameters"] == "swapped" and gf["update_rule"] == "miss_then_hit"
    assert gf["ground_method"] == "largest_plane" and gf["parameter_precision"] == "float"
    assert all(not spec.offline and spec.output == "cleaned_map" for spec in METHODS)


def test_every_spec_parameter_is_read_by_its_binary(tmp_path):
    """A params file with every declared parameter gives no 'unread key' warning."""
    from dynbench.adapters.params import write_params_file  # noqa: PLC0415

    seq = write(tmp_path, [grid(10.05, CELL, CELL)], [(0.0, 0.0, 0.0)])
    for spec in METHODS:
        params_file = tmp_path / f"{spec.name}.toml"
        write_params_file(params_file, spec.defaults())
        result = subprocess.run([str(binary(spec.name)), str(seq), str(params_file), str(tmp_path / spec.name)],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        assert result.stderr == "", result.stderr



@pytest.mark.parametrize("method", sorted(BINARIES))
def test_binaries_load_the_scalable_allocator(method):
    """The octree's nodes are 16 and 64 bytes; on glibc's malloc they take 32 and 80, a third of
    the method's peak memory. The binaries link oneTBB's malloc proxy, which replaces malloc by
    being loaded; a linker that drops unneeded libraries would drop it silently."""
    dynamic = subprocess.run(["readelf", "--dynamic", str(binary(method))], capture_output=True, text=True, check=True)
    needed = [line for line in dynamic.stdout.splitlines() if "(NEEDED)" in line]
    assert any("libtbbmalloc_proxy.so" in line for line in needed), needed


def test_presets_are_the_corrections_and_corrected_is_all_of_them():
    """Each preset undoes one published quirk (docs/methods/octomap.md); `corrected` undoes all
    of a method's, and every preset value is a legal choice of its parameter."""
    by_name = {spec.name: spec for spec in METHODS}
    assert set(by_name["octomap"].presets) == {"hit_wins", "double_parameters", "corrected"}
    assert set(by_name["octomap_g"].presets) == {"hit_wins", "double_parameters", "ground_by_plane_distance", "corrected"}
    assert set(by_name["octomap_gf"].presets) == {
        "hit_wins", "double_parameters", "ground_by_plane_distance", "sor_as_configured", "corrected"}
    for spec in METHODS:
        merged = {}
        for name, values in spec.presets.items():
            if name != "corrected":
                assert len(values) == 1, name
                merged.update(values)
        assert spec.presets["corrected"] == merged, spec.name
        params = {p.name: p for p in spec.parameters}
        for key, value in merged.items():
            assert value in params[key].choices and value != params[key].default, (spec.name, key)


def test_hit_wins_leaves_out_the_free_updates_of_hit_voxels(tmp_path):
    """Grazing ground rays pass through voxels other rays end in: the published rule updates
    those as free too (then as occupied), hit_wins only as occupied."""
    scans, origins, _ = ground_scene(np.random.default_rng(3), frames=3)
    seq = write(tmp_path, scans, origins)
    run("octomap", seq, tmp_path / "published", "profile = true")
    run("octomap", seq, tmp_path / "hit_wins", 'profile = true\nupdate_rule = "hit_wins"')
    published = np.genfromtxt(tmp_path / "published" / "profile.csv", delimiter=",", names=True)
    hit_wins = np.genfromtxt(tmp_path / "hit_wins" / "profile.csv", delimiter=",", names=True)
    assert (published["free_cells"] > hit_wins["free_cells"]).all()
    np.testing.assert_array_equal(published["occupied_cells"], hit_wins["occupied_cells"])


def test_the_resolution_is_held_in_float_unless_double_parameters(tmp_path):
    """0.1 as a float is 0.100000001490116...: x = 1.0 is in voxel 9 of that octree, in voxel 10
    of the exact one. Three later vertical rays through voxel 10 (at x = 1.05) free the point's
    voxel only in the exact octree."""
    point = np.array([[1.0, 0.05, 0.05]])
    below = np.array([[1.05, 0.05, -1.0]])
    seq = write(tmp_path, [point, below, below, below], [(0.0, 0.0, 0.0)] + [(1.05, 0.05, 5.0)] * 3)
    labels = {}
    for precision in ("float", "double"):
        run("octomap", seq, tmp_path / precision, f'parameter_precision = "{precision}"')
        labels[precision] = labels_of(tmp_path / precision)
    assert labels["float"].tolist() == [0, 0, 0, 0]
    assert labels["double"].tolist() == [1, 0, 0, 0]
