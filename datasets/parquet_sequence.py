"""The Parquet encoding of a sequence folder (dynbench's own: columnar and fast), read and written.

::

    frames.parquet   frame (uint32), x, y, z, intensity and every other field in the scans' order;
                     rows grouped by frame, one row group per frame; COUNT>1 fields as
                     fixed-size lists
    poses.parquet    frame, timestamp (nullable), tx ty tz qw qx qy qz, sensor (nullable), stem,
                     points (rows of that frame in frames.parquet)
    labels.parquet   label (uint8) per frames.parquet row, then any point annotations
    gt_cloud.parquet only when the labelled map is not the scans (kept as stored)
    raw_map.parquet  only when the prior map is not the concatenation of the scans
    sequence.toml    metadata, round-trip storage info, sha256 of every parquet file
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from dynbench.datasets.sequence import (
    POSE_COLUMNS,
    SEQUENCE_TOML,
    Sequence,
    read_sequence_toml,
    storage_from_toml,
    write_sequence_toml,
)
from dynbench.datasets.parquet_files import FRAMES, GT_CLOUD, LABELS, PARQUET_FILES, POSES, RAW_MAP  # noqa: F401
from dynbench.harness.errors import InputError


# --------------------------------------------------------------------------------------------
# structured numpy arrays <-> Arrow tables


def points_to_table(points: np.ndarray, leading: dict[str, np.ndarray] | None = None) -> pa.Table:
    """A structured array as an Arrow table, optional ``leading`` columns first."""
    columns, names = [], []
    for name, values in (leading or {}).items():
        columns.append(pa.array(values))
        names.append(name)
    for name in points.dtype.names:
        values = np.ascontiguousarray(points[name])
        if values.ndim == 2:  # a COUNT>1 field
            arr = pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])
        else:
            arr = pa.array(values)
        columns.append(arr)
        names.append(name)
    return pa.Table.from_arrays(columns, names=names)


def table_to_points(table: pa.Table, skip: tuple[str, ...] = ()) -> np.ndarray:
    """An Arrow table of numeric (or fixed-size list) columns as one structured array."""
    parts, data = [], {}
    for name in table.column_names:
        if name in skip:
            continue
        column = table.column(name).combine_chunks()
        if pa.types.is_fixed_size_list(column.type):
            width = column.type.list_size
            values = column.flatten().to_numpy(zero_copy_only=False).reshape(len(column), width)
            parts.append((name, values.dtype, (width,)))
        else:
            values = column.to_numpy(zero_copy_only=False)
            parts.append((name, values.dtype))
        data[name] = values
    out = np.empty(table.num_rows, np.dtype(parts))
    for name, values in data.items():
        out[name] = values
    return out


def read_table(path: Path, columns: list[str] | None = None) -> pa.Table:
    if not path.is_file():
        raise InputError("file does not exist", path)
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowInvalid, pa.ArrowException, OSError) as err:
        raise InputError(f"unreadable Parquet file: {err}", path) from None


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fp:
        for block in iter(lambda: fp.read(1 << 20), b""):
            digest.update(block)
    return "sha256:" + digest.hexdigest()


# --------------------------------------------------------------------------------------------
# reading


def read_poses_table(seq_dir: Path) -> pa.Table:
    table = read_table(Path(seq_dir) / POSES)
    missing = [c for c in ("frame", *POSE_COLUMNS, "stem", "points") if c not in table.column_names]
    if missing:
        raise InputError(f"missing columns {', '.join(missing)}", Path(seq_dir) / POSES)
    return table


def frame_offsets_of(poses: pa.Table) -> np.ndarray:
    counts = poses.column("points").to_numpy(zero_copy_only=False).astype(np.int64)
    return np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)


def read_parquet_sequence(seq_dir: str | Path) -> Sequence:
    seq_dir = Path(seq_dir)
    toml = read_sequence_toml(seq_dir)
    poses = read_poses_table(seq_dir)
    offsets = frame_offsets_of(poses)
    frames_table = read_table(seq_dir / FRAMES)
    if frames_table.num_rows != offsets[-1]:
        raise InputError(
            f"has {frames_table.num_rows} rows, {POSES} counts {offsets[-1]} points", seq_dir / FRAMES
        )
    points = table_to_points(frames_table, skip=("frame",))
    timestamps = poses.column("timestamp").to_numpy(zero_copy_only=False).astype(np.float64) if "timestamp" in poses.column_names else None
    if timestamps is not None and np.all(np.isnan(timestamps)):
        timestamps = None
    sensors = poses.column("sensor").to_pylist() if "sensor" in poses.column_names else None
    if sensors is not None and all(s is None for s in sensors):
        sensors = None
    seq = Sequence(
        frames=[points[offsets[i] : offsets[i + 1]] for i in range(len(offsets) - 1)],
        poses=np.stack([poses.column(c).to_numpy(zero_copy_only=False) for c in POSE_COLUMNS], 1).astype(np.float64),
        stems=[str(s) for s in poses.column("stem").to_pylist()],
        timestamps=timestamps,
        sensors=sensors,
        metadata=dict(toml.get("sequence", {})),
    )
    storage = storage_from_toml(toml)
    seq.metadata["storage"] = storage
    if (seq_dir / LABELS).is_file():
        labels = read_table(seq_dir / LABELS)
        if labels.num_rows != offsets[-1] or "label" not in labels.column_names:
            raise InputError(
                f"needs a label column with one row per {FRAMES} row ({offsets[-1]}), has {labels.num_rows} rows",
                seq_dir / LABELS,
            )
        seq.labels = labels.column("label").to_numpy(zero_copy_only=False).astype(np.uint8, copy=False)
        extra = table_to_points(labels, skip=("label",))
        seq.point_annotations = {n: extra[n].copy() for n in extra.dtype.names or ()}
    if (seq_dir / GT_CLOUD).is_file():
        seq.ground_truth = table_to_points(read_table(seq_dir / GT_CLOUD))
    seq.has_raw_map = bool(toml.get("storage", {}).get("has_raw_map", False))
    if (seq_dir / RAW_MAP).is_file():
        seq.raw_map = table_to_points(read_table(seq_dir / RAW_MAP))
        seq.has_raw_map = True
    return seq


# --------------------------------------------------------------------------------------------
# writing


def write_parquet_sequence(seq: Sequence, out_dir: str | Path) -> None:
    """Write ``seq`` into the (new, empty) folder ``out_dir`` in the Parquet encoding."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not seq.frames:
        raise InputError("a sequence needs at least one frame", out_dir)
    dtype = seq.frames[0].dtype
    for i, frame in enumerate(seq.frames):
        if frame.dtype != dtype:
            raise InputError(
                f"frame {i} has fields {frame.dtype} but frame 0 has {dtype}: Parquet needs one field set",
                out_dir,
            )
    schema = points_to_table(seq.frames[0][:0], {"frame": np.empty(0, np.uint32)}).schema
    with pq.ParquetWriter(out_dir / FRAMES, schema) as writer:
        for i, frame in enumerate(seq.frames):
            writer.write_table(points_to_table(frame, {"frame": np.full(len(frame), i, np.uint32)}))
    _write_poses(seq, out_dir / POSES)
    if seq.labels is not None:
        if len(seq.labels) != seq.num_points:
            raise InputError(f"{len(seq.labels)} labels for {seq.num_points} points", out_dir / LABELS)
        annotations = seq.point_annotations
        extra = np.empty(seq.num_points, [(n, v.dtype, v.shape[1:]) for n, v in annotations.items()])
        for name, values in annotations.items():
            extra[name] = values
        table = points_to_table(extra, {"label": np.asarray(seq.labels, np.uint8)})
        pq.write_table(table, out_dir / LABELS)
    if seq.ground_truth is not None:
        pq.write_table(points_to_table(seq.ground_truth), out_dir / GT_CLOUD)
    if seq.raw_map is not None:
        pq.write_table(points_to_table(seq.raw_map), out_dir / RAW_MAP)
    checksums = {name: file_sha256(out_dir / name) for name in PARQUET_FILES if (out_dir / name).is_file()}
    write_sequence_toml(out_dir, seq, encoding="parquet", checksums=checksums)


def _write_poses(seq: Sequence, path: Path) -> None:
    n = seq.num_frames
    poses = np.asarray(seq.poses, np.float64).reshape(n, 7)
    stems = seq.stems or [f"{i:06d}" for i in range(n)]
    timestamps = None if seq.timestamps is None else np.asarray(seq.timestamps, np.float64)
    columns = {
        "frame": pa.array(np.arange(n, dtype=np.uint32)),
        "timestamp": pa.array(timestamps, pa.float64(), from_pandas=True)
        if timestamps is not None
        else pa.nulls(n, pa.float64()),
    }
    for i, name in enumerate(POSE_COLUMNS):
        columns[name] = pa.array(poses[:, i])
    columns["sensor"] = pa.array(seq.sensors, pa.string()) if seq.sensors is not None else pa.nulls(n, pa.string())
    columns["stem"] = pa.array(stems, pa.string())
    columns["points"] = pa.array([len(f) for f in seq.frames], pa.int64())
    pq.write_table(pa.table(columns), path)
