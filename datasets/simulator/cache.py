"""Generated sequences cached on disk, keyed by preset, seed, scale and generator version.

``ensure_cached`` generates on first use. A per-key lock file serialises generation, so two
processes asking for the same key generate it once; the sequence folder appears by an atomic
rename, so nobody ever sees a half-written entry.
"""

from __future__ import annotations

import fcntl
from pathlib import Path

from dynbench.datasets.simulator.version import GENERATOR_VERSION

#: The encoding of cached sequences: the benchmark's own PCD folders, which every method reads.
CACHE_ENCODING = "pcd"


def cache_key(preset: str, seed: int = 0, scale: str = "default") -> str:
    return f"{preset}__seed{seed}__{scale}__gen{GENERATOR_VERSION}"


def cache_path(cache_dir: str | Path, preset: str, seed: int = 0, scale: str = "default") -> Path:
    return Path(cache_dir) / "synthetic" / cache_key(preset, seed, scale)


def ensure_cached(cache_dir: str | Path, preset: str, seed: int = 0, scale: str = "default") -> Path:
    """The cached sequence folder, generating and writing it first if it is missing."""
    target = cache_path(cache_dir, preset, seed, scale)
    if target.is_dir():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with open(target.parent / f".{target.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not target.is_dir():  # another process may have finished it while we waited
            # Only generating needs the simulator (and, through its ray caster, open3d): a cache
            # hit, every batch after the first, is a stat.
            from dynbench.datasets.io import write_sequence
            from dynbench.datasets.simulator.generate import simulate

            sim = simulate(preset, seed, scale)
            write_sequence(sim.sequence, target, encoding=CACHE_ENCODING, pcd_data="binary")
    return target
