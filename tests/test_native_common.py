"""The native foundation end to end: PCD files written by pypcd4, read by the installed
``dynbench_keep_all`` (dynbench_common's first user), its outputs read back; plus the C++ unit
tests through ctest."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pypcd4
import pytest
import tomli_w

from dynbench.datasets.io import write_sequence
from dynbench.datasets.simulator.generate import generate_sequence
from dynbench.harness.native import native_bin_dir

REPO = Path(__file__).resolve().parents[1]
ENCODINGS = ("ascii", "binary", "binary_compressed")


@pytest.fixture(scope="module")
def keep_all() -> Path:
    bin_dir = native_bin_dir()
    binary = bin_dir / "dynbench_keep_all" if bin_dir else None
    if binary is None or not binary.is_file():
        pytest.fail(f"dynbench_keep_all is not installed (bin dir: {bin_dir}); run `pip install -e .`")
    return binary


def make_scan(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """Fields around x y z that the reader must skip. Coordinates are multiples of 1/64, so they
    survive pypcd4's ascii (``%.10f``) exactly; half the points lie on z = 0 so that LZF
    compresses the data (pypcd4 falls back to ``binary`` when it cannot)."""
    xyz = np.round(rng.uniform(-40, 40, size=(n, 3)) * 64) / 64
    xyz[: n // 2, 2] = 0.0
    return {
        "ring": (np.arange(n) % 16).astype(np.uint16),
        "x": xyz[:, 0].astype(np.float32),
        "y": xyz[:, 1].astype(np.float32),
        "z": xyz[:, 2].astype(np.float32),
        "intensity": (np.arange(n) % 2).astype(np.float32),
        "t": np.linspace(0.0, 0.1, n),
    }


def write_scan(path: Path, scan: dict[str, np.ndarray], encoding: str, viewpoint=None) -> None:
    names = tuple(scan)
    cloud = pypcd4.PointCloud.from_points([scan[k] for k in names], names, [scan[k].dtype for k in names])
    if viewpoint is not None:
        cloud.metadata = cloud.metadata.derive(viewpoint=tuple(viewpoint))
    path.parent.mkdir(parents=True, exist_ok=True)
    cloud.save(path, encoding=pypcd4.Encoding(encoding))
    assert f"DATA {encoding}\n".encode() in path.read_bytes()[:1024], "pypcd4 changed the encoding"


def xyz(scan: dict[str, np.ndarray]) -> np.ndarray:
    return np.stack([scan["x"], scan["y"], scan["z"]], axis=1)


def run(binary: Path, *args: os.PathLike | str) -> subprocess.CompletedProcess:
    return subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True, timeout=60)


@pytest.fixture()
def params_file(tmp_path: Path) -> Path:
    path = tmp_path / "params.toml"
    path.write_text("")
    return path


@pytest.fixture()
def sequence(tmp_path: Path) -> tuple[Path, list[dict[str, np.ndarray]]]:
    """Three scans, one per encoding, written out of name order; a ground truth that must not be
    read (it is not a PCD file at all) and a raw map keep_all has no use for."""
    rng = np.random.default_rng(7)
    seq = tmp_path / "seq"
    scans = [make_scan(rng, n) for n in (500, 1, 800)]
    for index in (2, 0, 1):
        write_scan(seq / "pcd" / f"{index:06d}.pcd", scans[index], ENCODINGS[index], (index, 0, 1.73, 1, 0, 0, 0))
    (seq / "gt_cloud.pcd").write_bytes(b"not a PCD: a method that opens the ground truth fails here")
    write_scan(seq / "raw_map.pcd", scans[0], "binary")
    return seq, scans


def test_keep_all_writes_every_point_in_scan_order(keep_all, sequence, params_file, tmp_path):
    seq, scans = sequence
    out = tmp_path / "out" / "nested"  # created by the binary
    result = run(keep_all, seq, params_file, out)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""

    cleaned = pypcd4.PointCloud.from_path(out / "cleaned_map.pcd")
    assert cleaned.fields == ("x", "y", "z")
    assert cleaned.metadata.data == pypcd4.Encoding.BINARY
    np.testing.assert_array_equal(cleaned.numpy(), np.concatenate([xyz(s) for s in scans]))

    labels = np.fromfile(out / "labels.bin", dtype=np.uint8)
    assert labels.shape == (sum(len(s["x"]) for s in scans),)
    assert not labels.any()

    lines = (out / "timings.csv").read_text().splitlines()
    assert lines[0] == "frame,seconds"
    rows = [line.split(",") for line in lines[1:]]
    assert [int(frame) for frame, _ in rows] == [0, 1, 2]
    assert all(float(seconds) >= 0 for _, seconds in rows)
    assert sorted(p.name for p in out.iterdir()) == ["cleaned_map.pcd", "labels.bin", "timings.csv"]


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_each_encoding_reads_exactly(keep_all, encoding, params_file, tmp_path):
    scan = make_scan(np.random.default_rng(1), 2000)
    write_scan(tmp_path / "seq" / "pcd" / "000000.pcd", scan, encoding)
    assert run(keep_all, tmp_path / "seq", params_file, tmp_path / "out").returncode == 0
    np.testing.assert_array_equal(pypcd4.PointCloud.from_path(tmp_path / "out" / "cleaned_map.pcd").numpy(), xyz(scan))


def test_float64_coordinates(keep_all, params_file, tmp_path):
    points = np.array([[0.5, -1.25, 3.0], [1e3, 2e3, -3e3]])
    cloud = pypcd4.PointCloud.from_points(points, ("x", "y", "z"), (np.float64,) * 3)
    (tmp_path / "seq" / "pcd").mkdir(parents=True)
    cloud.save(tmp_path / "seq" / "pcd" / "000000.pcd", encoding=pypcd4.Encoding.BINARY)
    assert run(keep_all, tmp_path / "seq", params_file, tmp_path / "out").returncode == 0
    np.testing.assert_array_equal(pypcd4.PointCloud.from_path(tmp_path / "out" / "cleaned_map.pcd").numpy(), points)


def test_harness_params_file_is_accepted(keep_all, sequence, tmp_path):
    """A file as tomli_w writes it (multi-line arrays); keep_all has no parameters, so each key
    draws an `unused parameter` warning but the run succeeds."""
    seq, _ = sequence
    params = tmp_path / "params.toml"
    params.write_text(tomli_w.dumps({"resolutions": [2.5, 2.2, 2.0], "name": 'a "b"', "k": 3, "on": True}))
    result = run(keep_all, seq, params, tmp_path / "out")
    assert result.returncode == 0, result.stderr
    assert "warning: " in result.stderr and "unused parameter 'resolutions'" in result.stderr


def last_line(result: subprocess.CompletedProcess) -> str:
    return result.stderr.strip().splitlines()[-1]


def test_missing_sequence_folder(keep_all, params_file, tmp_path):
    result = run(keep_all, tmp_path / "nope", params_file, tmp_path / "out")
    assert result.returncode == 1
    assert last_line(result) == f"error: {tmp_path / 'nope'}: no such sequence folder"
    assert not (tmp_path / "out").exists()


def test_sequence_without_scans(keep_all, params_file, tmp_path):
    (tmp_path / "seq").mkdir()
    result = run(keep_all, tmp_path / "seq", params_file, tmp_path / "out")
    assert result.returncode == 1
    assert last_line(result).startswith(f"error: {tmp_path / 'seq' / 'pcd'}: no such folder")


@pytest.mark.parametrize(
    ("damage", "problem"),
    [
        (lambda data: data[:-7], "truncated"),
        (lambda data: data.replace(b"FIELDS", b"FIELDZ"), "bad PCD header (line 2): unknown header line 'FIELDZ'"),
        (lambda data: data.replace(b"FIELDS ring x y z", b"FIELDS ring a b c"), "no 'x' field"),
    ],
    ids=["truncated", "bad-header", "no-xyz"],
)
def test_corrupt_scan_names_the_file(keep_all, sequence, params_file, tmp_path, damage, problem):
    seq, _ = sequence
    scan = seq / "pcd" / "000001.pcd"  # written as binary
    scan.write_bytes(damage(scan.read_bytes()))
    result = run(keep_all, seq, params_file, tmp_path / "out")
    assert result.returncode == 1
    assert last_line(result).startswith(f"error: {scan}: ")
    assert problem in last_line(result)
    assert not (tmp_path / "out" / "cleaned_map.pcd").exists()


def test_corrupt_lzf_stream(keep_all, sequence, params_file, tmp_path):
    seq, _ = sequence
    scan = seq / "pcd" / "000002.pcd"  # written as binary_compressed
    data = bytearray(scan.read_bytes())
    body = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n") + 8
    data[body] = 0x3F  # the first chunk becomes a back-reference to before the output's start
    scan.write_bytes(bytes(data))
    result = run(keep_all, seq, params_file, tmp_path / "out")
    assert result.returncode == 1
    assert last_line(result).startswith(f"error: {scan}: binary_compressed data: corrupt LZF stream")


def test_bad_params_file(keep_all, sequence, tmp_path):
    seq, _ = sequence
    params = tmp_path / "params.toml"
    params.write_text("resolution = 0.1\nrings = [20, 30\n")
    result = run(keep_all, seq, params, tmp_path / "out")
    assert result.returncode == 1
    assert last_line(result) == f"error: {params}: line 2: array is never closed"

    result = run(keep_all, seq, tmp_path / "missing.toml", tmp_path / "out")
    assert result.returncode == 1
    assert last_line(result) == f"error: {tmp_path / 'missing.toml'}: no such params file"


def test_usage(keep_all):
    result = run(keep_all, "only-one-argument")
    assert result.returncode == 2
    assert result.stderr.startswith("usage: dynbench_keep_all SEQ_DIR PARAMS_FILE OUT_DIR")
    result = run(keep_all, "--help")
    assert result.returncode == 0 and result.stdout.startswith("usage: ")


def test_native_unit_tests_pass(tmp_path):
    """Configures the native tree with warnings as errors and the unit tests on, builds it, runs
    ctest. Not marked slow (~40 s on 2 cores): CI runs `make test`, and the C++ unit tests are
    the only check of the methods' pieces."""
    cmake, ctest = shutil.which("cmake"), shutil.which("ctest")
    if cmake is None or ctest is None:
        pytest.skip("cmake/ctest not on PATH")
    build = tmp_path / "build"
    generator = ["-G", "Ninja"] if shutil.which("ninja") else []
    configure = subprocess.run(
        [cmake, "-S", str(REPO), "-B", str(build), *generator, "-DBUILD_TESTING=ON", "-DDYNBENCH_WERROR=ON"],
        capture_output=True, text=True,
    )
    assert configure.returncode == 0, configure.stdout + configure.stderr
    if "GoogleTest not found" in configure.stderr:
        pytest.skip("GoogleTest is not installed (Debian: libgtest-dev)")
    built = subprocess.run([cmake, "--build", str(build), "-j2"], capture_output=True, text=True)
    assert built.returncode == 0, built.stdout[-5000:] + built.stderr[-5000:]
    tested = subprocess.run([ctest, "--output-on-failure"], cwd=build, capture_output=True, text=True)
    assert tested.returncode == 0, tested.stdout[-5000:]
    assert "100% tests passed" in tested.stdout

    # The k-NN benchmark (not a ctest test) on simulator scans: it fails unless nanoflann and
    # both kernel builds reach the same noise verdicts.
    seq = generate_sequence("kitti-urban", frames=3)
    write_sequence(seq, tmp_path / "seq")
    bench = subprocess.run([str(build / "tests" / "bench_neighbour_distances"), str(tmp_path / "seq"), "3", "1"],
                           capture_output=True, text=True)
    assert bench.returncode == 0, bench.stdout + bench.stderr
    assert "verdicts (noise or not) identical" in bench.stdout
