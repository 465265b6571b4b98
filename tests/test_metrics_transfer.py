"""The cleaned-map transfer against a brute-force float32 reference of the published tool's rule."""

from __future__ import annotations

import numpy as np
import pytest

from dynbench.harness.transfer import removed_by_cleaned_map, transfer_cell_index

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
def test_a_prebuilt_cell_index_of_either_cloud_gives_the_same_answer(seed):
    # Ground truth and output overlap only in part: output points below, above and far outside
    # the indexed cloud's grid (which starts at that cloud's own corner) must not confuse it.
    rng = np.random.default_rng(seed)
    gt = (rng.random((4000, 3)) * [4.0, 4.0, 1.0]).astype(np.float32)
    near = gt[rng.choice(len(gt), 2000, replace=False)] + (rng.normal(size=(2000, 3)) * 0.03).astype(np.float32)
    outside = (rng.random((300, 3)) * [8.0, 8.0, 2.0] - [2.0, 2.0, 0.5]).astype(np.float32)
    far = np.array([[-5e4, 0, 0], [0, 7e4, 0], [3e5, -3e5, 1e3]], np.float32)
    out = np.concatenate([near, outside, far])
    expected = brute_force_removed(gt, out, 0.05)
    assert 0 < expected.sum() < len(gt)
    for kwargs in ({}, {"gt_cells": transfer_cell_index(gt, 0.05)}, {"output_cells": transfer_cell_index(out, 0.05)},
                   {"output_cells": transfer_cell_index(out, 0.05, per_point=False)}):
        np.testing.assert_array_equal(removed_by_cleaned_map(gt, out, 0.05, **kwargs), expected)


def test_a_cell_index_of_a_cloud_too_large_for_packed_keys_leaves_it_to_the_tree():
    gt = np.array([[0, 0, 0], [1e5, 0, 0], [2e5, 0.01, 0]], np.float32)  # 2e5 m / 2.9 cm > 2^21 cubes
    out = np.array([[0.01, 0, 0], [2e5, 0, 0]], np.float32)
    index = transfer_cell_index(gt, 0.05)
    assert not index.usable
    assert removed_by_cleaned_map(gt, out, 0.05, gt_cells=index).tolist() == [False, True, False]


def test_a_cell_index_of_another_cloud_or_distance_is_refused():
    gt = np.zeros((4, 3), np.float32)
    with pytest.raises(ValueError, match="another cloud or distance"):
        removed_by_cleaned_map(gt, gt, 0.05, gt_cells=transfer_cell_index(gt, 0.1))
    with pytest.raises(ValueError, match="another cloud or distance"):
        removed_by_cleaned_map(gt, gt, 0.05, output_cells=transfer_cell_index(gt[:2], 0.05))


def test_an_index_of_many_cubes_gives_the_same_answer_as_one_of_few():
    # Past 2^16 occupied cubes the needles are sorted before the search: a second code path.
    rng = np.random.default_rng(5)
    out = (rng.random((120_000, 3)) * [20.0, 20.0, 2.0]).astype(np.float32)
    gt = np.concatenate([out[::2] + (rng.normal(size=(60_000, 3)) * 0.03).astype(np.float32),
                         (rng.random((20_000, 3)) * [20.0, 20.0, 2.0]).astype(np.float32)])
    many = transfer_cell_index(out, 0.05)
    assert len(many.occupied_keys) > 1 << 16
    few = transfer_cell_index(gt, 0.05)
    expected = removed_by_cleaned_map(gt, out, 0.05, gt_cells=few)
    assert 0 < expected.sum() < len(gt)
    np.testing.assert_array_equal(removed_by_cleaned_map(gt, out, 0.05, output_cells=many), expected)


def test_an_index_without_its_points_serves_only_as_the_other_cloud():
    gt = np.zeros((4, 3), np.float32)
    with pytest.raises(ValueError, match="without its points"):
        removed_by_cleaned_map(gt, gt, 0.05, gt_cells=transfer_cell_index(gt, 0.05, per_point=False))


@pytest.mark.parametrize("cell_m", [0.577, 0.1, 3.0])
def test_the_dense_cube_bitmap_answers_as_the_sorted_keys(cell_m, monkeypatch):
    """A small grid keeps its cubes as a bitmap too; the lookup must agree with the key search,
    on points inside, on the grid's edges and outside it."""
    import dynbench.harness.transfer as transfer

    rng = np.random.default_rng(7)
    cloud = (rng.random((3000, 3)) * [20, 10, 3]).astype(np.float32)
    others = np.vstack([(rng.random((5000, 3)) * [24, 14, 5] - 2).astype(np.float32), cloud[:50],
                        cloud.min(axis=0)[None], cloud.max(axis=0)[None]])
    dense = transfer.CellIndex(cloud, cell_m, per_point=False)
    monkeypatch.setattr(transfer, "_DENSE_CUBES", 0)
    keyed = transfer.CellIndex(cloud, cell_m, per_point=False)
    assert dense._dense is not None and keyed._dense is None
    got, expected = dense.shared_by(others), keyed.shared_by(others)
    np.testing.assert_array_equal(got, expected)
    assert expected[-52:-2].all() and 0 < expected[:5000].sum() < 5000  # the cloud's own points share


@pytest.mark.parametrize("seed", range(3))
def test_the_pair_search_in_small_pieces_matches_brute_force(seed, monkeypatch):
    """Undecided points processed a few at a time, on clouds dense enough that the candidate
    cells hold many points and many queries sit within reach of a cell face."""
    import dynbench.harness.transfer as transfer

    monkeypatch.setattr(transfer, "_PAIR_CHUNK", 7)
    rng = np.random.default_rng(seed)
    gt = (rng.random((900, 3)) * 0.6).astype(np.float32)
    out = (gt[rng.random(900) < 0.5] + (unit_vectors(rng, 1)[0] * 0.05).astype(np.float32))
    out = np.concatenate([out, (rng.random((300, 3)) * 0.6).astype(np.float32)])
    assert (removed_by_cleaned_map(gt, out, 0.05) == brute_force_removed(gt, out, 0.05)).all()
    assert (removed_by_cleaned_map(gt, out, 0.11) == brute_force_removed(gt, out, 0.11)).all()
