"""The in-memory form of a sequence, shared by both on-disk encodings (PCD and Parquet).

Conventions (see docs/file-contract.md):

- ``frames[i]`` is a numpy structured array of scan ``i`` in the **world** frame, with at least
  ``x``, ``y``, ``z`` (float32) and any further fields exactly as stored (``intensity``, ``rgb``,
  ...). Field names, dtypes and order are preserved through every conversion.
- ``poses[i]`` is the sensor pose of scan ``i`` in the world frame: ``tx ty tz qw qx qy qz``
  (float64), the PCD ``VIEWPOINT`` order.
- ``labels`` (optional) has one uint8 per point of the concatenated frames, in frame order:
  0 static, 1 dynamic. ``point_annotations`` holds further per-point columns of the same length
  (the simulator's ``actor_id`` and ``moving_now``), kept in ``labels.parquet``.
- ``raw_map`` is set only when the stored prior map is *not* the plain concatenation of the
  frames; ``has_raw_map`` says whether the sequence provides a prior map at all.
- ``ground_truth`` is set only when the stored labelled map is *not* the concatenation of the
  frames with their labels (a published gt_cloud with its own points); it is kept as stored.
  ``labels`` is then ``None`` when its points do not align with the frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

import tomllib

POSE_COLUMNS = ("tx", "ty", "tz", "qw", "qx", "qy", "qz")
STATIC, DYNAMIC = 0, 1


@dataclass
class Sequence:
    frames: list[np.ndarray]
    poses: np.ndarray
    stems: list[str]
    timestamps: np.ndarray | None = None
    sensors: list[str] | None = None
    labels: np.ndarray | None = None
    point_annotations: dict[str, np.ndarray] = field(default_factory=dict)
    has_raw_map: bool = False
    raw_map: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    ground_truth: np.ndarray | None = None

    @property
    def num_frames(self) -> int:
        return len(self.frames)

    @property
    def num_points(self) -> int:
        return int(sum(len(f) for f in self.frames))

    def frame_offsets(self) -> np.ndarray:
        """``offsets[i]:offsets[i+1]`` are frame ``i``'s rows in the concatenated points."""
        return np.concatenate([[0], np.cumsum([len(f) for f in self.frames])]).astype(np.int64)

    def xyz(self) -> np.ndarray:
        """All points as one (N, 3) float32 array, in frame order."""
        if not self.frames:
            return np.empty((0, 3), np.float32)
        return np.concatenate(
            [np.stack([f["x"], f["y"], f["z"]], axis=1).astype(np.float32, copy=False) for f in self.frames]
        )


# --------------------------------------------------------------------------------------------
# Helpers shared by both encodings (additions for datasets/pcd_sequence.py and parquet_sequence.py)

#: The metadata file of a sequence folder, in both encodings.
SEQUENCE_TOML = "sequence.toml"
SEQUENCE_FORMAT = "dynbench-sequence"
SEQUENCE_FORMAT_VERSION = 1
#: Key of ``Sequence.metadata`` that holds how the sequence was stored (PCD DATA kinds, ...),
#: so that a conversion back to the original encoding writes the same files.
STORAGE_KEY = "storage"


def concatenated_frames(frames: list[np.ndarray]) -> np.ndarray | None:
    """All frames as one structured array, or ``None`` when their field sets differ."""
    if not frames:
        return None
    dtype = frames[0].dtype
    if any(f.dtype != dtype for f in frames):
        return None
    return np.concatenate(frames)


def labelled_map(frames: list[np.ndarray], labels: np.ndarray, annotations: dict[str, np.ndarray]) -> np.ndarray:
    """The DynamicMap ``gt_cloud``: the concatenated frames with the label in ``intensity``
    (in the frames' own intensity dtype, or appended as float32), then the annotation columns."""
    points = concatenated_frames(frames)
    if points is None:
        raise ValueError("frames with different field sets cannot be concatenated into one map")
    parts = [(n, points.dtype.fields[n][0]) for n in points.dtype.names]
    if "intensity" not in points.dtype.names:
        parts.append(("intensity", np.dtype("<f4")))
    parts += [(name, values.dtype) for name, values in annotations.items()]
    out = np.empty(len(points), np.dtype(parts))
    for name in points.dtype.names:
        out[name] = points[name]
    out["intensity"] = labels
    for name, values in annotations.items():
        out[name] = values
    return out


#: Storage keys that ``write_sequence_toml`` derives from the sequence itself on every write.
DERIVED_STORAGE_KEYS = ("has_raw_map", "raw_map_is_concatenation", "fields")


def storage_from_toml(doc: dict[str, Any]) -> dict[str, Any]:
    """The round-trip part of a parsed ``sequence.toml``, without the keys derived on write."""
    return {k: v for k, v in doc.get("storage", {}).items() if k not in DERIVED_STORAGE_KEYS}


def dtype_schema(dtype: np.dtype) -> list[dict[str, Any]]:
    """A structured dtype as TOML-friendly rows: name, numpy type string, element count."""
    rows = []
    for name in dtype.names or ():
        sub = dtype.fields[name][0]
        base, shape = sub.subdtype if sub.subdtype is not None else (sub, ())
        rows.append({"name": name, "dtype": base.str, "count": int(np.prod(shape)) if shape else 1})
    return rows


def dtype_from_schema(rows: list[dict[str, Any]]) -> np.dtype:
    return np.dtype(
        [(r["name"], r["dtype"]) if r.get("count", 1) == 1 else (r["name"], r["dtype"], (r["count"],)) for r in rows]
    )


def read_sequence_toml(seq_dir: str | Path) -> dict[str, Any]:
    """The parsed ``sequence.toml`` of ``seq_dir``; raises ``InputError`` naming it."""
    from dynbench.harness.errors import InputError

    path = Path(seq_dir) / SEQUENCE_TOML
    try:
        with open(path, "rb") as fp:
            return tomllib.load(fp)
    except FileNotFoundError:
        raise InputError("file does not exist", path) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"not valid TOML: {err}", path) from None


def write_sequence_toml(
    seq_dir: str | Path,
    seq: Sequence,
    encoding: str,
    frames: dict[str, Any] | None = None,
    checksums: dict[str, str] | None = None,
    storage: dict[str, Any] | None = None,
) -> None:
    """Write ``sequence.toml``: metadata (sensor model, source, licence...), how the sequence is
    stored (for lossless conversion) and, for Parquet, the checksums of its files. ``storage``
    adds to (and overrides) the round-trip info the sequence was read with."""
    from dynbench.harness.errors import InputError

    merged = {**seq.metadata.get(STORAGE_KEY, {}), **(storage or {})}
    storage = {k: v for k, v in merged.items() if v is not None}
    storage["has_raw_map"] = bool(seq.has_raw_map or seq.raw_map is not None)
    storage["raw_map_is_concatenation"] = storage["has_raw_map"] and seq.raw_map is None
    if seq.frames:
        storage["fields"] = dtype_schema(seq.frames[0].dtype)
    doc: dict[str, Any] = {
        "format": SEQUENCE_FORMAT,
        "format_version": SEQUENCE_FORMAT_VERSION,
        "encoding": encoding,
        "sequence": {k: v for k, v in seq.metadata.items() if k != STORAGE_KEY},
        "storage": storage,
    }
    if frames:
        doc["frames"] = frames
    if checksums:
        doc["checksums"] = checksums
    path = Path(seq_dir) / SEQUENCE_TOML
    try:
        text = tomli_w.dumps(doc)
    except TypeError as err:
        raise InputError(f"sequence metadata cannot be written as TOML: {err}", path) from None
    path.write_text(text, encoding="utf-8")
