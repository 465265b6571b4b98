"""Sequence folders in either encoding: detect, read, write (atomically), and the fast paths the
metrics and methods use (ground truth and scan points without decoding everything)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Literal

import numpy as np

from dynbench.datasets import parquet_files, pcd_sequence
from dynbench.datasets.pcd import PCD_ENCODINGS, read_pcd_fields, read_pcd_xyz
from dynbench.datasets.sequence import Sequence
from dynbench.harness.errors import InputError

SequenceEncoding = Literal["pcd", "parquet"]
SEQUENCE_ENCODINGS: tuple[str, ...] = ("pcd", "parquet")


def detect_encoding(seq_dir: str | Path) -> SequenceEncoding:
    """``"parquet"`` when the folder has ``frames.parquet``, ``"pcd"`` when it has ``pcd/``."""
    seq_dir = Path(seq_dir)
    if not seq_dir.is_dir():
        raise InputError("sequence folder does not exist", seq_dir)
    if (seq_dir / parquet_files.FRAMES).is_file():
        return "parquet"
    if (seq_dir / pcd_sequence.SCANS_DIR).is_dir():
        return "pcd"
    raise InputError(
        f"not a sequence folder: it has neither {pcd_sequence.SCANS_DIR}/ nor {parquet_files.FRAMES}", seq_dir
    )


def read_sequence(seq_dir: str | Path) -> Sequence:
    """The whole sequence in memory, from either encoding."""
    if detect_encoding(seq_dir) == "parquet":
        from dynbench.datasets import parquet_sequence  # pyarrow: only Parquet sequences need it

        return parquet_sequence.read_parquet_sequence(seq_dir)
    return pcd_sequence.read_pcd_sequence(seq_dir)


def write_sequence(
    seq: Sequence,
    out_dir: str | Path,
    encoding: SequenceEncoding = "pcd",
    pcd_data: str | None = None,
    *,
    overwrite: bool = False,
) -> Path:
    """Write ``seq`` to ``out_dir`` all or nothing: into a temp sibling folder, then renamed.

    ``pcd_data`` (PCD encoding only) is the DATA kind of every file; ``None`` keeps the kinds the
    sequence was read with, ``binary`` otherwise. An existing ``out_dir`` is replaced only with
    ``overwrite=True`` (and only once the new one is complete).
    """
    out_dir = Path(out_dir)
    if encoding not in SEQUENCE_ENCODINGS:
        raise InputError(f"unknown sequence encoding {encoding!r} (expected pcd or parquet)", out_dir)
    if pcd_data is not None and pcd_data not in PCD_ENCODINGS:
        raise InputError(f"unknown PCD DATA kind {pcd_data!r} (expected {', '.join(PCD_ENCODINGS)})", out_dir)
    if out_dir.exists() and not overwrite:
        raise InputError("already exists (pass overwrite to replace it)", out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", suffix=".tmp", dir=out_dir.parent))
    try:
        if encoding == "parquet":
            from dynbench.datasets import parquet_sequence

            parquet_sequence.write_parquet_sequence(seq, tmp)
        else:
            pcd_sequence.write_pcd_sequence(seq, tmp, pcd_data)
        _replace_folder(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir


def _replace_folder(new: Path, target: Path) -> None:
    if not target.exists():
        os.replace(new, target)
        return
    # Move the old one aside first: the target name always holds a complete sequence.
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
    os.rmdir(old)
    os.replace(target, old)
    os.replace(new, target)
    shutil.rmtree(old, ignore_errors=True)


def read_ground_truth(seq_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The labelled map as ``(xyz (N, 3) float32, labels (N,) uint8)``, reading only what it needs:
    PCD reads only ``gt_cloud.pcd`` (x y z + label field); Parquet only x y z of the frames and
    the label column (or ``gt_cloud.parquet`` when the labelled map is not the scans)."""
    seq_dir = Path(seq_dir)
    if detect_encoding(seq_dir) == "pcd":
        path = seq_dir / pcd_sequence.GT_CLOUD
        if not path.is_file():
            raise InputError("no ground truth: file does not exist", path)
        header_names = _pcd_field_names(path)
        label_field = next((f for f in pcd_sequence.LABEL_FIELDS if f in header_names), None)
        if label_field is None:
            raise InputError("has no intensity (label) field", path)
        _, cols = read_pcd_fields(path, ["x", "y", "z", label_field])
        return _stack_xyz(cols), _as_labels(cols[label_field], path)
    import pyarrow.parquet as pq  # only the Parquet branch needs it

    from dynbench.datasets import parquet_sequence

    gt_path = seq_dir / parquet_files.GT_CLOUD
    if gt_path.is_file():
        names = pq.read_schema(gt_path).names
        label_field = next((f for f in pcd_sequence.LABEL_FIELDS if f in names), None)
        if label_field is None:
            raise InputError("has no intensity (label) column", gt_path)
        table = parquet_sequence.read_table(gt_path, ["x", "y", "z", label_field])
        cols = {n: table.column(n).to_numpy() for n in table.column_names}
        return _stack_xyz(cols), _as_labels(cols[label_field], gt_path)
    labels_path = seq_dir / parquet_files.LABELS
    if not labels_path.is_file():
        raise InputError("no ground truth: file does not exist", labels_path)
    xyz, _ = read_scan_points(seq_dir)
    labels = parquet_sequence.read_table(labels_path, ["label"]).column("label").to_numpy()
    if len(labels) != len(xyz):
        raise InputError(f"has {len(labels)} labels for {len(xyz)} points", labels_path)
    return xyz, labels.astype(np.uint8, copy=False)


def read_scan_points(seq_dir: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """All scan points as ``(xyz (N, 3) float32, frame_offsets (F + 1,) int64)``."""
    seq_dir = Path(seq_dir)
    if detect_encoding(seq_dir) == "pcd":
        scans = [read_pcd_xyz(p) for p in pcd_sequence.scan_paths(seq_dir)]
        offsets = np.concatenate([[0], np.cumsum([len(s) for s in scans])]).astype(np.int64)
        return (np.concatenate(scans) if scans else np.empty((0, 3), np.float32)), offsets
    from dynbench.datasets import parquet_sequence

    offsets = parquet_sequence.frame_offsets_of(parquet_sequence.read_poses_table(seq_dir))
    table = parquet_sequence.read_table(seq_dir / parquet_files.FRAMES, ["x", "y", "z"])
    cols = {n: table.column(n).to_numpy() for n in ("x", "y", "z")}
    return _stack_xyz(cols), offsets


def _pcd_field_names(path: Path) -> list[str]:
    from dynbench.datasets.pcd import read_pcd_header

    return [f.name for f in read_pcd_header(path).fields]


def _stack_xyz(cols: dict[str, np.ndarray]) -> np.ndarray:
    out = np.empty((len(cols["x"]), 3), np.float32)
    for i, name in enumerate(("x", "y", "z")):
        out[:, i] = cols[name]
    return out


def _as_labels(values: np.ndarray, path: Path) -> np.ndarray:
    labels = pcd_sequence.labels_from_field(values)
    if labels is None:
        raise InputError("labels must be whole numbers (0 static, 1 dynamic)", path)
    return labels
