"""Check a method's output before it is scored, as a benchmark's submission checker does.

Every check compares the output with the *staged inputs* (what the method saw), never with the
ground truth, so a run is validated the same way whatever the dataset:

- a cleaned map parses, has no NaN or infinite coordinate, and has no point farther than
  :data:`INVENTED_POINT_DISTANCE_M` from every input point (a method that invents points, or
  writes them in the wrong frame, is flagged);
- labels parse, there is one per input point, each is 0 or 1; scores (required for the
  ``scores`` output kind, optional otherwise) are finite numbers, one per point;
- a native ``labels.bin`` (raw uint8, one byte per point), with an optional ``scores.bin`` (raw
  float32, one per point), is checked the same way and converted to ``labels.parquet`` when
  labels or scores are the method's output (a method needs neither pyarrow nor a Parquet writer).

:func:`validate_output` returns a list of problems (empty when the output is valid); it never
raises for a bad output, only for a bug.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dynbench.harness.atomic import atomic_write_bytes
from dynbench.harness.errors import DynbenchError

#: An output point farther than this from every input point was not in the input: invented.
#: Generous on purpose: voxel-centre outputs (Octomap, ERASOR) move points by up to half a voxel
#: diagonal; a point a metre away from every measurement is not a moved measurement.
INVENTED_POINT_DISTANCE_M = 1.0

LABELS_BIN = "labels.bin"
SCORES_BIN = "scores.bin"
LABELS_PARQUET = "labels.parquet"


@dataclass
class StagedInputs:
    """What validation needs of the inputs: their point count, and their points (read lazily,
    only a cleaned map needs them)."""

    seq_dir: Path
    num_points: int
    _cloud: Any = None  # datasets.array_cache.CachedCloud, once read

    @classmethod
    def of(cls, seq_dir: Path) -> "StagedInputs":
        from dynbench.datasets import array_cache

        cloud = array_cache.cached_scan_points(seq_dir)  # an earlier run's on the same scans
        if cloud is not None:
            return cls(Path(seq_dir), len(cloud.xyz), cloud)
        return cls(Path(seq_dir), count_points(Path(seq_dir)))

    def _points(self):
        if self._cloud is None:
            from dynbench.datasets import array_cache

            # Staged scans are hard links to the sequence's: every run on it finds them read.
            self._cloud = array_cache.scan_points(self.seq_dir)
        return self._cloud

    def xyz(self) -> np.ndarray:
        return self._points().xyz


def count_points(seq_dir: Path) -> int:
    """Points of all scans, from the PCD headers or the Parquet metadata (no point is read)."""
    from dynbench.datasets.io import detect_encoding

    if detect_encoding(seq_dir) == "pcd":
        from dynbench.datasets.pcd import read_pcd_header
        from dynbench.datasets.pcd_sequence import scan_paths

        return sum(read_pcd_header(p).points for p in scan_paths(seq_dir))
    import pyarrow.parquet as pq

    return pq.read_metadata(seq_dir / "frames.parquet").num_rows


def validate_output(output_kind: str, output_path: Path, inputs: StagedInputs) -> list[str]:
    """Problems with ``output_path`` as an output of kind ``output_kind`` for ``inputs``."""
    try:
        if output_kind == "cleaned_map":
            return check_cleaned_map(output_path, inputs)
        return check_labels_parquet(output_path, inputs.num_points, need_scores=output_kind == "scores")
    except DynbenchError as err:
        return [str(err)]


def check_cleaned_map(path: Path, inputs: StagedInputs) -> list[str]:
    from dynbench.datasets import array_cache

    # Raises InputError naming the file: not a PCD, truncated, ... Read once for scoring too.
    points = array_cache.cleaned_map_points(path)
    problems = []
    if not np.isfinite(points).all():  # rows are counted (and dropped) only when some are bad
        finite = np.isfinite(points).all(axis=1)
        bad = len(points) - int(np.count_nonzero(finite))
        problems.append(f"{path.name}: {bad} of {len(points)} points have NaN or infinite coordinates")
        points = points[finite]
    if len(points):
        far = far_from_inputs(points, inputs.xyz(), INVENTED_POINT_DISTANCE_M)
        if far:
            problems.append(
                f"{path.name}: {far} of {len(points)} points are farther than "
                f"{INVENTED_POINT_DISTANCE_M:g} m from every input point (invented points?)"
            )
    return problems


def far_from_inputs(points: np.ndarray, inputs_xyz: np.ndarray, distance_m: float) -> int:
    """How many of ``points`` have no input point within ``distance_m``."""
    if len(inputs_xyz) == 0:
        return len(points)
    # The transfer of the metrics answers exactly this question with the roles swapped: which
    # of these points does the other cloud "not keep"?
    from dynbench.harness.transfer import removed_by_cleaned_map

    removed = removed_by_cleaned_map(points, inputs_xyz, distance_m)
    return int(np.count_nonzero(removed))


def check_labels_parquet(path: Path, num_points: int, *, need_scores: bool = False) -> list[str]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as err:
        return [f"{path.name}: not a readable Parquet file ({err})"]
    problems = []
    if "label" not in table.column_names:
        return [f"{path.name}: no 'label' column (columns: {', '.join(table.column_names) or 'none'})"]
    if table.num_rows != num_points:
        problems.append(f"{path.name}: {table.num_rows} labels for {num_points} input points (one per point, in input order)")
    column = table.column("label")
    if not (pa.types.is_integer(column.type) or pa.types.is_boolean(column.type)):
        problems.append(f"{path.name}: column 'label' must be integers 0/1, not {column.type}")
    elif column.null_count:
        problems.append(f"{path.name}: column 'label' has {column.null_count} missing values")
    else:
        problems += _binary_problems(column.to_numpy().astype(np.int64), f"{path.name}: column 'label'")
    if "score" in table.column_names:
        score = table.column("score")
        if not (pa.types.is_floating(score.type) or pa.types.is_integer(score.type)):
            problems.append(f"{path.name}: column 'score' must be numbers, not {score.type}")
        elif score.null_count:
            problems.append(f"{path.name}: column 'score' has {score.null_count} missing values")
        else:
            bad = int(np.count_nonzero(~np.isfinite(score.to_numpy().astype(np.float64))))
            if bad:
                problems.append(f"{path.name}: column 'score' has {bad} NaN or infinite values")
    elif need_scores:
        problems.append(f"{path.name}: no 'score' column, and this method's output kind is 'scores'")
    return problems


def check_labels_bin(path: Path, num_points: int) -> tuple[np.ndarray | None, list[str]]:
    """The labels of a native ``labels.bin`` and the problems with it."""
    size = path.stat().st_size
    if size != num_points:
        return None, [f"{path.name}: {size} bytes (labels) for {num_points} input points (one byte per point)"]
    labels = np.fromfile(path, dtype=np.uint8)
    problems = _binary_problems(labels, path.name)
    return (None if problems else labels), problems


def check_scores_bin(path: Path, num_points: int) -> tuple[np.ndarray | None, list[str]]:
    """The scores of a ``scores.bin`` (raw little-endian float32, one per point) and its problems."""
    size = path.stat().st_size
    if size != 4 * num_points:
        return None, [f"{path.name}: {size} bytes for {num_points} input points (one float32 per point)"]
    scores = np.fromfile(path, dtype="<f4")
    bad = int(np.count_nonzero(~np.isfinite(scores)))
    if bad:
        return None, [f"{path.name}: {bad} NaN or infinite scores"]
    return scores, []


def write_labels_parquet(path: Path, labels: np.ndarray, scores: np.ndarray | None = None) -> None:
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = {"label": pa.array(labels.astype(np.uint8, copy=False))}
    if scores is not None:
        columns["score"] = pa.array(scores.astype(np.float32, copy=False))
    buffer = io.BytesIO()
    pq.write_table(pa.table(columns), buffer)
    atomic_write_bytes(path, buffer.getvalue())


def _binary_problems(labels: np.ndarray, what: str) -> list[str]:
    outside = (labels != 0) & (labels != 1)
    bad = int(np.count_nonzero(outside))
    if not bad:
        return []
    examples = ", ".join(str(v) for v in np.unique(labels[outside])[:5])
    return [f"{what}: {bad} labels outside {{0, 1}} (e.g. {examples})"]
