"""Stage a fresh input folder that holds only what a method may see.

Files are hard-linked (copied across file systems), never symlinked: a symlink would hand the
method the path of the original sequence folder, and the ground truth next to it.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from dynbench.harness.methods import MethodSpec

GROUND_TRUTH_FILES = ("gt_cloud.pcd", "gt_cloud.parquet", "labels.parquet")


def _link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def stage_inputs(spec: MethodSpec, seq_dir: Path, staged: Path) -> Path:
    """Fill ``staged`` (which must not exist) with the scans in ``spec.input_encoding``.

    Offline methods also get the prior map (``raw_map.pcd``, built from the scans when the
    sequence has none). Only a method that declares ``needs_ground_truth`` (the oracle
    baseline) gets the ground truth.
    """
    from dynbench.datasets.io import detect_encoding, read_sequence, write_sequence
    from dynbench.datasets.pcd_sequence import scan_paths

    seq_dir = Path(seq_dir)
    source_encoding = detect_encoding(seq_dir)
    if source_encoding == spec.input_encoding == "pcd":
        for scan in scan_paths(seq_dir):
            _link_or_copy(scan, staged / "pcd" / scan.name)
        raw_map = seq_dir / "raw_map.pcd"
        if spec.offline and raw_map.exists():
            _link_or_copy(raw_map, staged / "raw_map.pcd")
        elif spec.offline:
            _write_raw_map(staged)
    else:
        sequence = read_sequence(seq_dir)
        sequence.labels = None
        sequence.ground_truth = None
        sequence.point_annotations = {}
        if not spec.offline:
            sequence.has_raw_map = False
            sequence.raw_map = None
        else:
            sequence.has_raw_map = True
        write_sequence(sequence, staged, encoding=spec.input_encoding)
        for name in GROUND_TRUTH_FILES:
            (staged / name).unlink(missing_ok=True)
        if spec.offline and spec.input_encoding == "pcd" and not (staged / "raw_map.pcd").exists():
            _write_raw_map(staged)
    if spec.needs_ground_truth:
        _stage_ground_truth(seq_dir, staged)
    return staged


def _write_raw_map(staged: Path) -> None:
    import numpy as np

    from dynbench.datasets.pcd import read_pcd, write_pcd
    from dynbench.datasets.pcd_sequence import scan_paths

    clouds = [read_pcd(p).points for p in scan_paths(staged)]
    write_pcd(staged / "raw_map.pcd", np.concatenate(clouds))


def _stage_ground_truth(seq_dir: Path, staged: Path) -> None:
    """Stage ``gt_cloud.pcd`` (xyz + label in intensity) for the oracle baseline only."""
    import numpy as np

    from dynbench.datasets.io import read_ground_truth
    from dynbench.datasets.pcd import write_pcd

    xyz, labels = read_ground_truth(seq_dir)
    cloud = np.empty(len(xyz), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("intensity", "f4")])
    cloud["x"], cloud["y"], cloud["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    cloud["intensity"] = labels
    write_pcd(staged / "gt_cloud.pcd", cloud)
