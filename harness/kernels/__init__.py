"""The harness's compiled scoring kernels (``libdynbench_kernels.so``, built from the C++ beside
this file by the package's CMake and installed into ``dynbench/lib``), called through ctypes.

Only the C++ standard library is behind them, and only plain arrays cross: float32 ``(N, 3)``
points in, one uint8 per point out. A kernel's answer never depends on its thread count.
"""

from __future__ import annotations

import ctypes
import os
from functools import lru_cache
from pathlib import Path

import numpy as np

import dynbench

LIBRARY_NAME = "libdynbench_kernels.so"
#: A library elsewhere (a plain ``cmake -B build`` tree's ``build/lib/libdynbench_kernels.so``).
LIBRARY_ENV = "DYNBENCH_KERNELS_LIBRARY"
#: Threads the kernels use; by default every CPU this process may run on.
THREADS_ENV = "DYNBENCH_KERNEL_THREADS"
_ABI_VERSION = 5


def library_path() -> Path:
    override = os.environ.get(LIBRARY_ENV)
    if override:
        return Path(override)
    for root in getattr(dynbench, "__path__", []):
        candidate = Path(root) / "lib" / LIBRARY_NAME
        if candidate.is_file():
            return candidate
    raise RuntimeError(f"dynbench's compiled kernels are not installed ({LIBRARY_NAME} is not in "
                       f"dynbench/lib): reinstall the package (make install), or set {LIBRARY_ENV}")


@lru_cache(maxsize=1)
def _library() -> ctypes.CDLL:
    path = library_path()
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as err:
        raise RuntimeError(f"{path}: cannot load dynbench's compiled kernels ({err})") from None
    if lib.dynbench_kernels_abi_version() != _ABI_VERSION:
        raise RuntimeError(f"{path}: kernels ABI {lib.dynbench_kernels_abi_version()}, this harness needs "
                           f"{_ABI_VERSION}: reinstall the package")
    points = np.ctypeslib.ndpointer(np.float32, flags="C_CONTIGUOUS")
    lib.dynbench_removed_by_cleaned_map.argtypes = [
        points, ctypes.c_size_t, points, ctypes.c_size_t, ctypes.c_float, ctypes.c_uint,
        np.ctypeslib.ndpointer(np.uint8, flags="C_CONTIGUOUS"), ctypes.c_char_p, ctypes.c_size_t,
    ]
    lib.dynbench_removed_by_cleaned_map.restype = ctypes.c_int
    int32s = np.ctypeslib.ndpointer(np.int32, flags="C_CONTIGUOUS")
    int64s = np.ctypeslib.ndpointer(np.int64, flags="C_CONTIGUOUS")
    uint8s = np.ctypeslib.ndpointer(np.uint8, flags="C_CONTIGUOUS")
    lib.dynbench_pcl_voxel_grid_build.argtypes = [
        points, ctypes.c_size_t, uint8s, ctypes.c_float, int64s, np.ctypeslib.ndpointer(np.intc, flags="C_CONTIGUOUS"),
        ctypes.c_uint, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_size_t), ctypes.c_char_p,
        ctypes.c_size_t,
    ]
    lib.dynbench_pcl_voxel_grid_build.restype = ctypes.c_int
    lib.dynbench_pcl_voxel_grid_take.argtypes = [ctypes.c_void_p, int32s, int32s, int64s, points, uint8s]
    lib.dynbench_pcl_voxel_grid_take.restype = None
    lib.dynbench_centroids_and_labels.argtypes = [
        points, ctypes.c_size_t, np.ctypeslib.ndpointer(np.uint8, flags="C_CONTIGUOUS"), int32s, int64s,
        ctypes.c_size_t, ctypes.c_uint, points, np.ctypeslib.ndpointer(np.uint8, flags="C_CONTIGUOUS"),
        ctypes.c_char_p, ctypes.c_size_t,
    ]
    lib.dynbench_centroids_and_labels.restype = ctypes.c_int
    lib.dynbench_mark_freedom_voxels.argtypes = [
        points, ctypes.c_size_t, ctypes.c_double, int64s, int64s, ctypes.c_void_p, ctypes.c_int, uint8s,
        ctypes.c_char_p, ctypes.c_size_t,
    ]
    lib.dynbench_mark_freedom_voxels.restype = ctypes.c_int
    lib.dynbench_voxel_prpr_match.argtypes = [
        points, ctypes.c_size_t, uint8s, int32s, int32s, int64s, points, uint8s, ctypes.c_size_t,
        np.ctypeslib.ndpointer(np.intc, flags="C_CONTIGUOUS"), int64s, uint8s, ctypes.c_double, ctypes.c_uint,
        int64s, ctypes.c_char_p, ctypes.c_size_t,
    ]
    lib.dynbench_voxel_prpr_match.restype = ctypes.c_int
    return lib


def kernel_threads() -> int:
    configured = os.environ.get(THREADS_ENV)
    if configured:
        try:
            threads = int(configured)
        except ValueError:
            raise ValueError(f"{THREADS_ENV}={configured!r}: not a whole number of threads") from None
        if threads < 1:
            raise ValueError(f"{THREADS_ENV}={configured!r}: at least one thread")
        return threads
    return len(os.sched_getaffinity(0))


def _points(xyz: np.ndarray) -> np.ndarray:
    array = np.ascontiguousarray(xyz, dtype=np.float32)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"points must be an (N, 3) array, not {xyz.shape}")
    return array


def _call(name: str, *args) -> None:
    error = ctypes.create_string_buffer(512)
    if getattr(_library(), name)(*args, error, len(error)) != 0:
        raise RuntimeError(f"{name} failed: {error.value.decode(errors='replace')}")


def removed_by_cleaned_map(gt_xyz: np.ndarray, output_xyz: np.ndarray, threshold: np.float32) -> np.ndarray:
    """Per ground-truth point, True where no output point is within ``threshold`` by the float32
    rule of :mod:`dynbench.harness.transfer` (which documents it)."""
    gt, output = _points(gt_xyz), _points(output_xyz)
    removed = np.empty(len(gt), dtype=np.uint8)
    _call("dynbench_removed_by_cleaned_map", gt, len(gt), output, len(output), float(threshold), kernel_threads(),
          removed)
    return removed.view(bool)


def pcl_voxel_grid(xyz: np.ndarray, labels: np.ndarray, voxel_m: np.float32, low: np.ndarray,
                   bits: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(order, starts, keys, centroids, voxel_labels)``: the points grouped by packed PCL voxel
    key, as ``harness/kernels/voxel_grid.hpp`` states (int32 rows and starts)."""
    cloud = _points(xyz)
    handle, voxels = ctypes.c_void_p(), ctypes.c_size_t()
    _call("dynbench_pcl_voxel_grid_build", cloud, len(cloud), np.ascontiguousarray(labels, np.uint8), float(voxel_m),
          np.ascontiguousarray(low, np.int64), np.ascontiguousarray(bits, np.intc), kernel_threads(),
          ctypes.byref(handle), ctypes.byref(voxels))
    v = voxels.value
    order, starts = np.empty(len(cloud), np.int32), np.empty(v, np.int32)
    keys, centroids, voxel_labels = np.empty(v, np.int64), np.empty((v, 3), np.float32), np.empty(v, np.uint8)
    _library().dynbench_pcl_voxel_grid_take(handle, order, starts, keys, centroids, voxel_labels)
    return order, starts, keys, centroids, voxel_labels


def centroids_and_labels(xyz: np.ndarray, labels: np.ndarray, rows: np.ndarray, starts: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Per run ``rows[starts[j]: starts[j + 1]]`` (the last to the end of ``rows``): its float32
    centroid and the label of its point nearest to it; see ``harness/kernels/voxel_grid.hpp``."""
    cloud = _points(xyz)
    rows = np.ascontiguousarray(rows, dtype=np.int32)
    bounds = np.append(np.asarray(starts, np.int64), len(rows))
    if len(rows) and (rows.min() < 0 or rows.max() >= len(cloud)):
        raise ValueError("a row outside the cloud")
    if len(starts) and (bounds[0] != 0 or np.any(np.diff(bounds) <= 0)):
        raise ValueError("runs must start at row 0 and be non-empty")
    centroids = np.empty((len(starts), 3), dtype=np.float32)
    run_labels = np.empty(len(starts), dtype=np.uint8)
    _call("dynbench_centroids_and_labels", cloud, len(cloud), np.ascontiguousarray(labels, np.uint8), rows,
          bounds, len(starts), kernel_threads(), centroids, run_labels)
    return centroids, run_labels


def mark_freedom_voxels(xyz: np.ndarray, voxel_m: float, low: np.ndarray, dims: np.ndarray, occupied: np.ndarray,
                        labels: np.ndarray | None = None, want_dynamic: bool = False) -> None:
    """Set ``occupied[cell]`` (a bool per cell of the box ``low``, ``dims``) for the points in the
    box (with ``labels``: only the static ones, or the dynamic ones for ``want_dynamic``), by
    FreeDOM's voxel index; see ``harness/kernels/voxel_grid.hpp``."""
    cloud = _points(xyz)
    if occupied.dtype != np.bool_ or not occupied.flags["C_CONTIGUOUS"] or occupied.size != int(np.prod(dims)):
        raise ValueError("occupied must be a contiguous bool array with one entry per cell")
    label_array = None if labels is None else np.ascontiguousarray(labels, np.uint8)
    if label_array is not None and len(label_array) != len(cloud):
        raise ValueError(f"{len(label_array)} labels for {len(cloud)} points")
    _call("dynbench_mark_freedom_voxels", cloud, len(cloud), 1.0 / float(voxel_m), np.ascontiguousarray(low, np.int64),
          np.ascontiguousarray(dims, np.int64), None if label_array is None else label_array.ctypes.data,
          int(want_dynamic), occupied.view(np.uint8))


def voxel_prpr_match(xyz: np.ndarray, labels: np.ndarray, order: np.ndarray, starts: np.ndarray, keys: np.ndarray,
                     centroids: np.ndarray, voxel_labels: np.ndarray, bits: tuple[int, int, int],
                     dims: tuple[int, int, int], kept: np.ndarray, match_distance_m: float) -> tuple[int, int, int]:
    """``(static_preserved, dynamic_preserved, estimate_voxels)`` of ERASOR's voxel-wise match on a
    grid from :func:`pcl_voxel_grid`, for a match radius below the voxel; see
    ``harness/kernels/voxel_grid.hpp``."""
    cloud = _points(xyz)
    per_point = len(order) == len(kept) == len(labels) == len(cloud)
    per_voxel = len(starts) == len(keys) == len(voxel_labels) == len(centroids)
    if not (per_point and per_voxel):
        raise ValueError("the grid, the labels and the kept flags must all be of this cloud")
    counts = np.zeros(3, np.int64)
    _call("dynbench_voxel_prpr_match", cloud, len(cloud), np.ascontiguousarray(labels, np.uint8),
          np.ascontiguousarray(order, np.int32), np.ascontiguousarray(starts, np.int32),
          np.ascontiguousarray(keys, np.int64), _points(centroids), np.ascontiguousarray(voxel_labels, np.uint8),
          len(starts), np.ascontiguousarray(bits, np.intc), np.ascontiguousarray(dims, np.int64),
          np.ascontiguousarray(kept, np.uint8), float(match_distance_m), kernel_threads(), counts)
    return int(counts[0]), int(counts[1]), int(counts[2])
