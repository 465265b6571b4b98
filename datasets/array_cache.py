"""Sequence arrays kept in memory between the runs of one process (a pool or a Dask worker).

A batch runs every method on one dataset before the next (``plan_batch``'s order), and every run
reads the same ground truth (to score it) and the same scans (to validate a cleaned map against
what the method saw). Read here, they are read once per worker and dataset instead of once per
run, and so is what is built over them (the transfer's cell index, kept in ``derived``).

An entry is keyed by the identity of every file in the folder it was read from (for the scans,
of the scan files only: an offline method's staged inputs have a raw map besides): name,
device, inode, size and modification time (ns). A file rewritten in place (new size or mtime) or
replaced (new inode) is read again. A method's staged inputs are hard links to the sequence's
scans, so every run's staged folder finds the same entry. One entry per kind is kept, since the
arrays of a 17 M-point map take hundreds of MB: the batch's next dataset replaces the last one.

The cached arrays are read-only: code that tried to change them in place would raise instead of
silently changing the next run's ground truth.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

FolderIdentity = tuple[tuple[str, int, int, int, int], ...]


@dataclass
class CachedCloud:
    xyz: np.ndarray  # (N, 3) float32, read-only
    labels: np.ndarray | None  # (N,) uint8, read-only; None for scans
    #: What users built over these arrays, by what it was built for (e.g. a cell size). It lives
    #: and dies with the entry, so it can never outlive the arrays it was computed from.
    derived: dict[Any, Any] = field(default_factory=dict)

    def derive(self, key: Any, make: Callable[[], Any]) -> Any:
        """What ``make()`` builds over these arrays, built once per entry and ``key``."""
        if key not in self.derived:
            self.derived[key] = make()
        return self.derived[key]


def folder_identity(folder: Path, include: Callable[[str], bool] | None = None) -> FolderIdentity:
    """Every non-hidden file below ``folder`` (whose relative name ``include`` accepts) by
    relative name and (device, inode, size, mtime)."""
    entries = []
    for root, dirs, names in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for name in sorted(names):
            if name.startswith("."):
                continue
            path = os.path.join(root, name)
            rel = os.path.relpath(path, folder)
            if include is not None and not include(rel):
                continue
            stat = os.stat(path)
            entries.append((rel, stat.st_dev, stat.st_ino, stat.st_size, stat.st_mtime_ns))
    return tuple(entries)


def _is_scan_file(rel: str) -> bool:
    """What ``read_scan_points`` reads: the PCD scans, or the Parquet frames and poses. Not a
    raw map, which only offline methods are staged with: their runs share the others' entry."""
    from dynbench.datasets import parquet_files

    return rel.startswith("pcd" + os.sep) or rel in (parquet_files.FRAMES, parquet_files.POSES)


class _Slot:
    """The one cached entry of one kind, and the lock that keeps two threads from both loading."""

    def __init__(self, include: Callable[[str], bool] | None = None) -> None:
        self.lock = threading.Lock()
        self.include = include  # the files of the folder the entry depends on (None: all)
        self.identity: FolderIdentity | None = None
        self.value: CachedCloud | None = None

    def get(self, folder: Path, load: Callable[[Path], CachedCloud]) -> CachedCloud:
        with self.lock:
            identity = folder_identity(folder, self.include)
            if self.value is None or identity != self.identity:
                self.value, self.identity = None, None  # release the old arrays before reading the new
                value = load(folder)
                # Identity taken again after reading: a file changed meanwhile is not cached as read.
                if folder_identity(folder, self.include) == identity:
                    self.value, self.identity = value, identity
                return value
            return self.value

    def peek(self, folder: Path) -> CachedCloud | None:
        """The entry if it is for ``folder``'s files as they are now, else None (nothing is read)."""
        with self.lock:
            if self.value is not None and folder_identity(folder, self.include) == self.identity:
                return self.value
            return None

    def clear(self) -> None:
        with self.lock:
            self.value, self.identity = None, None


_GROUND_TRUTH = _Slot()
_SCAN_POINTS = _Slot(_is_scan_file)


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _load_ground_truth(seq_dir: Path) -> CachedCloud:
    from dynbench.datasets.io import read_ground_truth

    xyz, labels = read_ground_truth(seq_dir)
    return CachedCloud(_read_only(xyz), _read_only(labels))


def _load_scan_points(seq_dir: Path) -> CachedCloud:
    from dynbench.datasets.io import read_scan_points

    return CachedCloud(_read_only(read_scan_points(seq_dir)[0]), None)


def ground_truth(seq_dir: str | Path) -> CachedCloud:
    """The labelled map of ``seq_dir`` (``read_ground_truth``), read once while its files stay the same."""
    return _GROUND_TRUTH.get(Path(seq_dir), _load_ground_truth)


def scan_points(seq_dir: str | Path) -> CachedCloud:
    """All scan points of ``seq_dir`` (``read_scan_points``), read once while its files stay the same."""
    return _SCAN_POINTS.get(Path(seq_dir), _load_scan_points)


class _FileSlot:
    """The points of the one PCD file read last, while that file stays the same."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.identity: tuple | None = None
        self.value: np.ndarray | None = None

    def get(self, path: Path) -> np.ndarray:
        from dynbench.datasets.pcd import read_pcd_xyz

        with self.lock:
            stat = os.stat(path)
            identity = (os.path.abspath(path), stat.st_dev, stat.st_ino, stat.st_size, stat.st_mtime_ns)
            if self.value is None or identity != self.identity:
                self.value, self.identity = None, None  # release the old map before reading
                self.value, self.identity = _read_only(read_pcd_xyz(path)), identity
            return self.value

    def clear(self) -> None:
        with self.lock:
            self.value, self.identity = None, None


_CLEANED_MAP = _FileSlot()


def cleaned_map_points(path: str | Path) -> np.ndarray:
    """The points of a method's cleaned map (``read_pcd_xyz``): validating it and scoring it read
    the file once. Kept until the next run's map replaces it."""
    return _CLEANED_MAP.get(Path(path))


def cached_scan_points(seq_dir: str | Path) -> CachedCloud | None:
    """The scan points of ``seq_dir`` if they are in memory already, else None (nothing is read)."""
    return _SCAN_POINTS.peek(Path(seq_dir))


def clear() -> None:
    """Forget every entry (the arrays go when their last user lets them go)."""
    _GROUND_TRUTH.clear()
    _SCAN_POINTS.clear()
    _CLEANED_MAP.clear()
