"""The sha256 of every file of the default suite, as the cache writes it, and a check against the
committed record (``suite_checksums.json``).

The record is what "bit-reproducible" means in practice: any x86-64 or aarch64 machine, at any
thread count, must regenerate these bytes (docs/simulator.md says how that is achieved and which
machines were tried). Rewrite it only together with a ``GENERATOR_VERSION`` bump, into the
source tree (an installed package's copy is not what is committed)::

    python -m dynbench.datasets.simulator.checksums --write datasets/simulator/suite_checksums.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

from dynbench.datasets.simulator.version import GENERATOR_VERSION

RECORD = Path(__file__).with_name("suite_checksums.json")
SEED = 0
SCALE = "default"


def sequence_checksums(preset: str, seed: int = SEED, scale: str = SCALE) -> dict[str, str]:
    """``{relative path: sha256}`` of the folder the cache would hold for this key."""
    from dynbench.datasets.io import write_sequence
    from dynbench.datasets.simulator.cache import CACHE_ENCODING
    from dynbench.datasets.simulator.generate import simulate

    sequence = simulate(preset, seed, scale).sequence
    with tempfile.TemporaryDirectory(prefix="dynbench-checksums-") as tmp:
        out = Path(tmp) / "sequence"
        write_sequence(sequence, out, encoding=CACHE_ENCODING, pcd_data="binary")
        return {f.relative_to(out).as_posix(): hashlib.sha256(f.read_bytes()).hexdigest()
                for f in sorted(out.rglob("*")) if f.is_file()}


def load_record(path: Path = RECORD) -> dict:
    return json.loads(path.read_text())


def compare(preset: str, record: dict | None = None) -> list[str]:
    """The files of ``preset`` whose bytes differ from the record (empty: all match)."""
    record = load_record() if record is None else record
    if record["generator_version"] != GENERATOR_VERSION:
        return [f"record is for generator version {record['generator_version']}, this is {GENERATOR_VERSION}"]
    want = record["presets"][preset]
    got = sequence_checksums(preset, record["seed"], record["scale"])
    return sorted(name for name in set(want) | set(got) if want.get(name) != got.get(name))


def main(argv: list[str] | None = None) -> int:
    from dynbench.datasets.simulator.presets import PRESETS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", metavar="PATH", type=Path, default=None,
                        help=f"write the record to PATH (the source tree's {RECORD.name}) instead of checking")
    parser.add_argument("presets", nargs="*", help="presets to check (default: all)")
    args = parser.parse_args(argv)
    if args.write is not None:
        record = {"generator_version": GENERATOR_VERSION, "seed": SEED, "scale": SCALE,
                  "presets": {name: sequence_checksums(name) for name in PRESETS}}
        args.write.write_text(json.dumps(record, indent=1, sort_keys=False) + "\n")
        print(f"wrote {args.write}")
        return 0
    failed = 0
    record = load_record()
    for name in args.presets or list(PRESETS):
        bad = compare(name, record)
        failed += bool(bad)
        print(f"{name}: {'ok' if not bad else 'DIFFERS: ' + ', '.join(bad[:5]) + (' ...' if len(bad) > 5 else '')}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
