"""The per-process cache of a sequence's ground truth and scan points, on real files: reused while
the files stay the same, read again as soon as one changes (content, mtime or inode)."""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest

from conftest import make_sequence
from dynbench.adapters.staging import stage_inputs
from dynbench.datasets import array_cache
from dynbench.datasets.io import read_ground_truth, write_sequence
from dynbench.datasets.pcd import read_pcd, write_pcd
from dynbench.harness.evaluation import EvalInputs, evaluate
from dynbench.harness.registry import get_registry


@pytest.fixture(autouse=True)
def empty_cache():
    array_cache.clear()
    yield
    array_cache.clear()


@pytest.fixture
def seq(tmp_path):
    path = tmp_path / "seq"
    write_sequence(make_sequence(num_frames=3, points_per_frame=200), path, encoding="pcd")
    return path


def _flip_labels_in_place(seq):
    """Rewrite gt_cloud.pcd with other labels and the same size (only its mtime and inode differ)."""
    gt_path = seq / "gt_cloud.pcd"
    cloud = read_pcd(gt_path).points
    cloud["intensity"] = 1 - cloud["intensity"]
    size = gt_path.stat().st_size
    write_pcd(gt_path, cloud)
    assert gt_path.stat().st_size == size


def test_the_ground_truth_is_read_once_and_cannot_be_changed(seq):
    first = array_cache.ground_truth(seq)
    assert array_cache.ground_truth(seq) is first
    xyz, labels = read_ground_truth(seq)
    np.testing.assert_array_equal(first.xyz, xyz)
    np.testing.assert_array_equal(first.labels, labels)
    with pytest.raises(ValueError, match="read-only"):
        first.labels[0] = 1


def test_a_rewritten_ground_truth_is_read_again_with_what_was_built_over_it(seq):
    first = array_cache.ground_truth(seq)
    first.derived["something"] = "built from the old labels"
    _flip_labels_in_place(seq)
    second = array_cache.ground_truth(seq)
    assert second is not first
    assert second.derived == {}
    np.testing.assert_array_equal(second.labels, 1 - first.labels)


def test_a_replaced_file_with_the_old_size_and_mtime_is_read_again(seq):
    gt_path = seq / "gt_cloud.pcd"
    first = array_cache.ground_truth(seq)
    before = gt_path.stat()
    replacement = seq / "new.tmp"
    shutil.copy2(gt_path, replacement)
    cloud = read_pcd(replacement).points
    cloud["intensity"] = 1 - cloud["intensity"]
    write_pcd(replacement, cloud)
    os.utime(replacement, ns=(before.st_atime_ns, before.st_mtime_ns))
    os.replace(replacement, gt_path)  # a new inode under the old name, size and mtime
    assert (gt_path.stat().st_size, gt_path.stat().st_mtime_ns) == (before.st_size, before.st_mtime_ns)
    np.testing.assert_array_equal(array_cache.ground_truth(seq).labels, 1 - first.labels)


def test_a_new_scan_is_a_new_entry_and_a_new_ground_truth_file_too(seq):
    scans, truth = array_cache.scan_points(seq), array_cache.ground_truth(seq)
    last = sorted((seq / "pcd").iterdir())[-1]
    shutil.copy2(last, seq / "pcd" / "000099.pcd")
    assert len(array_cache.scan_points(seq).xyz) == len(scans.xyz) + 200
    assert array_cache.ground_truth(seq) is not truth  # any file of the sequence counts for it


def test_staged_inputs_of_every_run_share_one_entry(seq, tmp_path):
    spec = get_registry().methods["keep_all"]
    first = array_cache.scan_points(stage_inputs(spec, seq, tmp_path / "run1" / "input"))
    again = array_cache.scan_points(stage_inputs(spec, seq, tmp_path / "run2" / "input"))
    assert again is first  # hard links: the same files under another folder
    assert len(first.xyz) == 600


def test_scoring_after_the_ground_truth_changed_uses_the_new_one(seq, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    xyz, labels = read_ground_truth(seq)
    kept = np.zeros(int((labels == 0).sum()), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    kept["x"], kept["y"], kept["z"] = xyz[labels == 0].T
    write_pcd(out / "cleaned_map.pcd", kept)  # every static point kept, every dynamic one removed

    perfect = evaluate(seq, out)["pointwise"]
    assert (perfect["SA"], perfect["DA"]) == (100.0, 100.0)
    assert EvalInputs.load(seq, out)._truth.derived  # the transfer's cell index, kept with the entry
    _flip_labels_in_place(seq)
    flipped = evaluate(seq, out)["pointwise"]
    assert (flipped["SA"], flipped["DA"]) == (0.0, 0.0)


def test_a_file_overwritten_in_place_is_read_again(seq, tmp_path):
    gt_path = seq / "gt_cloud.pcd"
    first = array_cache.ground_truth(seq)
    cloud = read_pcd(gt_path).points
    cloud["intensity"] = 1 - cloud["intensity"]
    write_pcd(tmp_path / "flipped.pcd", cloud)
    inode = gt_path.stat().st_ino
    with open(gt_path, "r+b") as handle:  # the same inode, new bytes: only size/mtime can tell
        handle.write((tmp_path / "flipped.pcd").read_bytes())
    assert gt_path.stat().st_ino == inode
    np.testing.assert_array_equal(array_cache.ground_truth(seq).labels, 1 - first.labels)


def test_an_offline_methods_inputs_with_a_raw_map_share_the_scans_entry(seq, tmp_path):
    online = array_cache.scan_points(stage_inputs(get_registry().methods["keep_all"], seq, tmp_path / "a" / "input"))
    offline_spec = next(s for s in get_registry().methods if s.offline and s.input_encoding == "pcd")
    staged = stage_inputs(offline_spec, seq, tmp_path / "b" / "input")
    assert (staged / "raw_map.pcd").is_file()
    assert array_cache.scan_points(staged) is online


def test_staged_inputs_count_their_points_from_the_cached_scans_while_they_match(seq, tmp_path):
    from dynbench.adapters.validate_output import StagedInputs

    spec = get_registry().methods["keep_all"]
    assert array_cache.cached_scan_points(seq) is None  # nothing read yet: counted from headers
    assert StagedInputs.of(seq).num_points == 600
    array_cache.scan_points(seq)
    staged = stage_inputs(spec, seq, tmp_path / "run" / "input")
    assert array_cache.cached_scan_points(staged) is not None
    assert StagedInputs.of(staged).num_points == 600
    (staged / "pcd" / sorted(p.name for p in (staged / "pcd").iterdir())[0]).unlink()  # a scan gone
    assert array_cache.cached_scan_points(staged) is None
    assert StagedInputs.of(staged).num_points == 400


def test_a_cleaned_map_is_read_once_for_validation_and_scoring_until_it_is_rewritten(seq, tmp_path):
    path = tmp_path / "cleaned_map.pcd"
    xyz = read_ground_truth(seq)[0]
    cloud = np.zeros(len(xyz), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    cloud["x"], cloud["y"], cloud["z"] = xyz.T
    write_pcd(path, cloud)
    first = array_cache.cleaned_map_points(path)
    assert array_cache.cleaned_map_points(path) is first
    assert EvalInputs.load(seq, path).output.points is first
    write_pcd(path, cloud[:100])  # the next run's map under the same name
    assert len(array_cache.cleaned_map_points(path)) == 100
