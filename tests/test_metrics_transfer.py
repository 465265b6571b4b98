"""The cleaned-map transfer against a brute-force float32 reference of the published tool's rule."""

from __future__ import annotations

import numpy as np
import pytest

from dynbench.harness.transfer import removed_by_cleaned_map

THRESHOLD = np.float32(0.05)


def brute_force_removed(gt: np.ndarray, out: np.ndarray, distance_m: float) -> np.ndarray:
    """export_eval_pcd.cpp, all pairs: removed iff sqrtf(min float32 squared distance) > 0.05f."""
    gt = gt.astype(np.float32)
    out = out.astype(np.float32)
    diff = gt[:, None, :] - out[None, :, :]
    d2 = diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1] + diff[..., 2] * diff[..., 2]
    return np.sqrt(d2.min(axis=1), dtype=np.float32) > np.float32(distance_m)


def unit_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_exactly_at_threshold_is_kept_and_next_float_up_is_removed():
    at = THRESHOLD
    above = np.nextafter(THRESHOLD, np.float32(1))
    gt = np.array([[0, 0, 0], [10, 0, 0], [20, 0, 0], [0, 20, 0]], np.float32)
    out = np.array([[at, 0, 0], [10, above, 0], [20, 0, -at], [0, 20, above]], np.float32)
    # Single-axis offsets: float32 sqrt(x*x) == x exactly, so these are exactly 0.05 m / one ulp over.
    assert removed_by_cleaned_map(gt, out, 0.05).tolist() == [False, True, False, True]
    assert brute_force_removed(gt, out, 0.05).tolist() == [False, True, False, True]


def test_ties_and_duplicates_do_not_change_the_decision():
    gt = np.array([[0, 0, 0], [5, 5, 5], [9, 9, 9]], np.float32)
    out = np.array(
        [[THRESHOLD, 0, 0], [-THRESHOLD, 0, 0], [0, THRESHOLD, 0],  # three output points tied at 0.05
         [5, 5, 5], [5, 5, 5],  # duplicates, distance 0
         [9.06, 9, 9], [8.94, 9, 9]],  # tied, both too far
        np.float32,
    )
    assert removed_by_cleaned_map(gt, out, 0.05).tolist() == [False, False, True]
    assert brute_force_removed(gt, out, 0.05).tolist() == [False, False, True]


def test_a_crowd_on_the_border_is_searched_whole():
    """Hundreds of output points within the float32 border band of one ground-truth point: the
    nearest-first search widens until it has all of them, and one exactly at 0.05 m keeps it."""
    over = np.nextafter(THRESHOLD, np.float32(1))
    crowd = np.tile(np.array([[over, 0, 0], [0, over, 0], [0, 0, -over]], np.float32), (100, 1))
    gt = np.zeros((2, 3), np.float32)
    gt[1] = [10, 0, 0]
    for out, expected in ((crowd, [True, True]),
                          (np.vstack([crowd, [[0, 0, THRESHOLD]], crowd + [10, 0, 0]]), [False, True])):
        out = out.astype(np.float32)
        assert brute_force_removed(gt, out, 0.05).tolist() == expected
        assert removed_by_cleaned_map(gt, out, 0.05).tolist() == expected


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_brute_force_on_random_clouds_with_points_on_the_shell(seed):
    rng = np.random.default_rng(seed)
    gt = (rng.random((3000, 3)) * [3.0, 3.0, 1.0] + [100.0, -50.0, 2.0]).astype(np.float32)
    near = gt[rng.choice(len(gt), 1200, replace=False)]
    # Output points at distances right around the threshold: exactly 0.05, and a few ulps either side.
    radius = THRESHOLD + rng.integers(-3, 4, len(near)).astype(np.float32) * np.float32(3e-9)
    shell = (near + unit_vectors(rng, len(near)) * radius[:, None]).astype(np.float32)
    exact_copies = gt[rng.choice(len(gt), 500, replace=False)]
    axis_offsets = gt[:300] + np.float32(0.05) * np.eye(3, dtype=np.float32)[rng.integers(0, 3, 300)]
    scattered = (rng.random((800, 3)) * [3.0, 3.0, 1.0] + [100.0, -50.0, 2.0]).astype(np.float32)
    out = np.concatenate([shell, exact_copies, axis_offsets.astype(np.float32), scattered, shell[:50]])
    expected = brute_force_removed(gt, out, 0.05)
    got = removed_by_cleaned_map(gt, out, 0.05)
    assert 0 < expected.sum() < len(gt)
    np.testing.assert_array_equal(got, expected)


def test_other_distances_match_brute_force():
    rng = np.random.default_rng(7)
    gt = (rng.random((1500, 3)) * 2.0).astype(np.float32)
    out = (rng.random((1500, 3)) * 2.0).astype(np.float32)
    for distance in (0.0, 0.02, 0.1, 0.3):
        np.testing.assert_array_equal(removed_by_cleaned_map(gt, out, distance), brute_force_removed(gt, out, distance))


def test_empty_output_removes_everything_and_empty_gt_gives_empty():
    gt = np.zeros((4, 3), np.float32)
    assert removed_by_cleaned_map(gt, np.empty((0, 3), np.float32), 0.05).tolist() == [True] * 4
    assert removed_by_cleaned_map(np.empty((0, 3), np.float32), gt, 0.05).shape == (0,)


@pytest.mark.parametrize("seed", [3, 4])
def test_clouds_that_overlap_in_part_or_lie_far_apart_match_brute_force(seed):
    # Output points below, above and far outside the ground truth: the grid spans both clouds,
    # and 3e5 m between points makes it coarser than the distance (still exact, only slower).
    rng = np.random.default_rng(seed)
    gt = (rng.random((4000, 3)) * [4.0, 4.0, 1.0]).astype(np.float32)
    near = gt[rng.choice(len(gt), 2000, replace=False)] + (rng.normal(size=(2000, 3)) * 0.03).astype(np.float32)
    outside = (rng.random((300, 3)) * [8.0, 8.0, 2.0] - [2.0, 2.0, 0.5]).astype(np.float32)
    far = np.array([[-5e4, 0, 0], [0, 7e4, 0], [3e5, -3e5, 1e3]], np.float32)
    out = np.concatenate([near, outside, far])
    expected = brute_force_removed(gt, out, 0.05)
    assert 0 < expected.sum() < len(gt)
    np.testing.assert_array_equal(removed_by_cleaned_map(gt, out, 0.05), expected)
    wide = np.array([[0, 0, 0], [1e5, 0, 0], [2e5, 0.01, 0]], np.float32)
    assert removed_by_cleaned_map(wide, np.array([[0.01, 0, 0], [2e5, 0, 0]], np.float32), 0.05).tolist() == [False, True, False]


def test_nan_and_infinite_points_are_within_reach_of_nothing():
    gt = np.array([[0, 0, 0], [np.nan, 0, 0], [1, 1, 1], [2, 2, 2]], np.float32)
    out = np.array([[0, 0, 0], [np.nan, 0, 0], [1, np.inf, 1], [2, 2, 2.04]], np.float32)
    assert removed_by_cleaned_map(gt, out, 0.05).tolist() == [False, True, True, False]


@pytest.mark.parametrize("threads", ["1", "2", "7"])
def test_the_answer_does_not_depend_on_the_kernel_thread_count(threads, monkeypatch):
    """Enough points that the kernel splits the work (pieces of 65536 points) on every thread count."""
    from dynbench.harness import kernels

    rng = np.random.default_rng(11)
    out = (rng.random((150_000, 3)) * [20.0, 20.0, 2.0]).astype(np.float32)
    gt = np.concatenate([out[::2] + (rng.normal(size=(75_000, 3)) * 0.03).astype(np.float32),
                         (rng.random((75_000, 3)) * [20.0, 20.0, 2.0]).astype(np.float32)])
    monkeypatch.setenv(kernels.THREADS_ENV, "1")
    expected = removed_by_cleaned_map(gt, out, 0.05)
    assert 0 < expected.sum() < len(gt)
    monkeypatch.setenv(kernels.THREADS_ENV, threads)
    np.testing.assert_array_equal(removed_by_cleaned_map(gt, out, 0.05), expected)


def test_a_bad_thread_count_or_a_missing_kernel_library_is_a_clear_error(monkeypatch, tmp_path):
    from dynbench.harness import kernels

    gt = np.zeros((2, 3), np.float32)
    monkeypatch.setenv(kernels.THREADS_ENV, "many")
    with pytest.raises(ValueError, match=f"{kernels.THREADS_ENV}='many'"):
        removed_by_cleaned_map(gt, gt, 0.05)
    monkeypatch.delenv(kernels.THREADS_ENV)
    with pytest.raises(ValueError, match=r"\(N, 3\) array"):
        kernels.removed_by_cleaned_map(np.zeros((2, 2), np.float32), gt, np.float32(0.05))
    kernels._library.cache_clear()
    monkeypatch.setenv(kernels.LIBRARY_ENV, str(tmp_path / "missing.so"))
    try:
        with pytest.raises(RuntimeError, match="missing.so: cannot load dynbench's compiled kernels"):
            removed_by_cleaned_map(gt, gt, 0.05)
    finally:
        monkeypatch.delenv(kernels.LIBRARY_ENV)
        kernels._library.cache_clear()


@pytest.mark.parametrize("seed", range(3))
def test_dense_clouds_with_many_points_per_cell_match_brute_force(seed):
    """Clouds dense enough that the cells hold many points and many queries sit within reach of a
    cell face."""
    rng = np.random.default_rng(seed)
    gt = (rng.random((900, 3)) * 0.6).astype(np.float32)
    out = (gt[rng.random(900) < 0.5] + (unit_vectors(rng, 1)[0] * 0.05).astype(np.float32))
    out = np.concatenate([out, (rng.random((300, 3)) * 0.6).astype(np.float32)])
    assert (removed_by_cleaned_map(gt, out, 0.05) == brute_force_removed(gt, out, 0.05)).all()
    assert (removed_by_cleaned_map(gt, out, 0.11) == brute_force_removed(gt, out, 0.11)).all()
