"""The DynamicMap PCD encoding of a sequence folder, read and written.

::

    pcd/NNNNNN.pcd   one scan per file, world frame, VIEWPOINT = sensor pose; sorted by name
    gt_cloud.pcd     the concatenated scans, label in ``intensity`` (0 static, 1 dynamic),
                     then any point annotations (``actor_id`` ...) as extra fields
    raw_map.pcd      optional prior map
    sequence.toml    optional: metadata, timestamps, sensor names, how each file was stored

A ``gt_cloud.pcd`` whose points are not exactly the scans (a published archive's own labelled
map) is kept as :attr:`Sequence.ground_truth`, untouched.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from dynbench.datasets.pcd import PcdCloud, read_pcd, write_pcd
from dynbench.datasets.sequence import (
    SEQUENCE_TOML,
    STORAGE_KEY,
    Sequence,
    concatenated_frames,
    labelled_map,
    read_sequence_toml,
    storage_from_toml,
    write_sequence_toml,
)
from dynbench.harness.errors import InputError

SCANS_DIR = "pcd"
GT_CLOUD = "gt_cloud.pcd"
RAW_MAP = "raw_map.pcd"
#: Fields that may carry the label in a gt_cloud, in order of preference.
LABEL_FIELDS = ("intensity", "label")


def is_scan_file(path: Path) -> bool:
    """The one rule for which files of ``pcd/`` are scans, here and in the native reader
    (``list_scan_files`` in plugins/common/src/sequence.cpp; tests/test_scan_listing.py checks
    that both agree): a regular file, or a link to one, named ``*.pcd`` (lower case) and not
    hidden. Hidden files (``.name.pcd``, macOS ``._name.pcd``) are what editors, copies and
    archivers leave behind, never scans."""
    return path.suffix == ".pcd" and not path.name.startswith(".") and path.is_file()


def scan_paths(seq_dir: Path) -> list[Path]:
    """The scan files of a PCD sequence (:func:`is_scan_file`) in time order: sorted by file name,
    code point by code point (byte order of their UTF-8 names, as the native reader sorts)."""
    scans = Path(seq_dir) / SCANS_DIR
    if not scans.is_dir():
        raise InputError(f"no {SCANS_DIR}/ folder of scans", seq_dir)
    paths = sorted((p for p in scans.iterdir() if is_scan_file(p)), key=lambda p: p.name)
    if not paths:
        raise InputError(f"{SCANS_DIR}/ holds no .pcd scans", seq_dir)
    return paths


def same_points(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit-for-bit equality of two arrays (NaNs equal to themselves)."""
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def labels_from_field(values: np.ndarray) -> np.ndarray | None:
    """``values`` as uint8 labels, or ``None`` when they are not whole numbers in 0..255."""
    if values.dtype == np.uint8:
        return values.copy()
    as_int = values.astype(np.uint8)
    with np.errstate(invalid="ignore"):
        return as_int if np.array_equal(as_int.astype(values.dtype), values) else None


def read_pcd_sequence(seq_dir: str | Path) -> Sequence:
    seq_dir = Path(seq_dir)
    clouds = [read_pcd(p) for p in scan_paths(seq_dir)]
    stems = [p.stem for p in scan_paths(seq_dir)]
    frames = [c.points for c in clouds]
    toml = read_sequence_toml(seq_dir) if (seq_dir / SEQUENCE_TOML).is_file() else {}
    metadata = dict(toml.get("sequence", {}))
    storage = storage_from_toml(toml)
    storage["pcd_data"] = _common_encoding(clouds)
    seq = Sequence(
        frames=frames,
        poses=np.stack([c.viewpoint for c in clouds]).astype(np.float64),
        stems=stems,
        timestamps=_timestamps(toml, len(frames), seq_dir),
        sensors=_sensors(toml, len(frames), seq_dir),
        metadata=metadata,
    )
    gt_path = seq_dir / GT_CLOUD
    if gt_path.is_file():
        gt = read_pcd(gt_path)
        storage["gt_pcd_data"] = gt.encoding
        _attach_ground_truth(seq, gt.points)
    raw_path = seq_dir / RAW_MAP
    if raw_path.is_file():
        raw = read_pcd(raw_path)
        storage["raw_map_pcd_data"] = raw.encoding
        seq.has_raw_map = True
        concatenation = concatenated_frames(frames)
        if concatenation is None or not same_points(raw.points, concatenation):
            seq.raw_map = raw.points
    seq.metadata[STORAGE_KEY] = storage
    return seq


def _common_encoding(clouds: list[PcdCloud]) -> str | list[str]:
    kinds = [c.encoding for c in clouds]
    return kinds[0] if len(set(kinds)) == 1 else kinds


def _timestamps(toml: dict, n: int, seq_dir: Path) -> np.ndarray | None:
    values = toml.get("frames", {}).get("timestamps")
    if values is None:
        return None
    if len(values) != n:
        raise InputError(f"sequence.toml lists {len(values)} timestamps for {n} scans", seq_dir)
    return np.asarray(values, np.float64)


def _sensors(toml: dict, n: int, seq_dir: Path) -> list[str] | None:
    values = toml.get("frames", {}).get("sensors")
    if values is None:
        return None
    if len(values) != n:
        raise InputError(f"sequence.toml lists {len(values)} sensor names for {n} scans", seq_dir)
    return [str(v) for v in values]


def _attach_ground_truth(seq: Sequence, gt: np.ndarray) -> None:
    """Labels (and annotations) per scan point when gt_cloud is the scans; else keep it whole."""
    label_field = next((f for f in LABEL_FIELDS if f in (gt.dtype.names or ())), None)
    xyz = seq.xyz() if concatenated_frames(seq.frames) is not None else None
    gt_xyz = np.stack([gt["x"], gt["y"], gt["z"]], 1).astype(np.float32) if "z" in gt.dtype.names else None
    aligned = xyz is not None and gt_xyz is not None and same_points(gt_xyz, xyz)
    labels = labels_from_field(gt[label_field]) if aligned and label_field else None
    if labels is None:
        seq.ground_truth = gt
        return
    frame_fields = set(seq.frames[0].dtype.names)
    annotations = {n: gt[n].copy() for n in gt.dtype.names if n not in frame_fields and n != label_field}
    seq.labels = labels
    seq.point_annotations = annotations
    try:
        rebuilt = labelled_map(seq.frames, labels, annotations)
    except ValueError:
        rebuilt = None
    if rebuilt is None or not same_points(rebuilt, gt):
        seq.ground_truth = gt  # aligned, but stored differently from what we would write: keep it


def write_pcd_sequence(seq: Sequence, out_dir: str | Path, pcd_data: str | None = None) -> None:
    """Write ``seq`` into the (new, empty) folder ``out_dir`` in the DynamicMap PCD encoding.

    ``pcd_data`` is the DATA kind of every file; ``None`` keeps the kinds the sequence was read
    with (``binary`` for a sequence that never was a PCD folder).
    """
    out_dir = Path(out_dir)
    if not seq.frames:
        raise InputError("a sequence needs at least one frame", out_dir)
    storage = seq.metadata.get(STORAGE_KEY, {})
    stems = seq.stems or [f"{i:06d}" for i in range(seq.num_frames)]
    if len(stems) != seq.num_frames or sorted(stems) != list(stems) or len(set(stems)) != len(stems):
        raise InputError("scan stems must be unique and sort in frame order", out_dir)
    frame_kinds = _frame_encodings(pcd_data or storage.get("pcd_data", "binary"), seq.num_frames, out_dir)
    scans = out_dir / "pcd"
    scans.mkdir(parents=True, exist_ok=True)
    for stem, points, pose, kind in zip(stems, seq.frames, seq.poses, frame_kinds):
        write_pcd(scans / f"{stem}.pcd", points, pose, kind)
    gt_kind = pcd_data or storage.get("gt_pcd_data", "binary")
    raw_kind = pcd_data or storage.get("raw_map_pcd_data", "binary")
    written = {"pcd_data": frame_kinds[0] if len(set(frame_kinds)) == 1 else frame_kinds}
    if seq.ground_truth is not None or seq.labels is not None:
        written["gt_pcd_data"] = gt_kind
    if seq.has_raw_map or seq.raw_map is not None:
        written["raw_map_pcd_data"] = raw_kind
    if seq.ground_truth is not None:
        write_pcd(out_dir / GT_CLOUD, seq.ground_truth, encoding=gt_kind)
    elif seq.labels is not None:
        try:
            gt = labelled_map(seq.frames, seq.labels, seq.point_annotations)
        except ValueError as err:
            raise InputError(f"cannot write {GT_CLOUD}: {err}", out_dir) from None
        write_pcd(out_dir / GT_CLOUD, gt, encoding=gt_kind)
    if seq.has_raw_map or seq.raw_map is not None:
        raw = seq.raw_map if seq.raw_map is not None else concatenated_frames(seq.frames)
        if raw is None:
            raise InputError(f"cannot write {RAW_MAP}: the scans have different field sets", out_dir)
        write_pcd(out_dir / RAW_MAP, raw, encoding=raw_kind)
    frames_table = {}
    if seq.timestamps is not None:
        frames_table["timestamps"] = [float(t) for t in seq.timestamps]
    if seq.sensors is not None:
        frames_table["sensors"] = list(seq.sensors)
    write_sequence_toml(out_dir, seq, encoding="pcd", frames=frames_table, storage=written)


def _frame_encodings(kind: str | list[str], n: int, out_dir: Path) -> list[str]:
    if isinstance(kind, str):
        return [kind] * n
    if len(kind) != n:
        return [Counter(kind).most_common(1)[0][0]] * n
    return list(kind)
