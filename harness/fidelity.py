"""Fidelity: does a reference method do, point for point, what its published build does?

A fidelity fixture is a sequence folder (either encoding) with a ``published.npz`` beside it: for
every published build of the DynamicMap benchmark, its verdict on every ground-truth point
(``<build>_removed``, ``np.packbits`` of one bool per point, True = the build's cleaned map has no
point within 0.05 m) and a ``summary`` JSON (each build's SA / DA / AA, wall seconds, output size
and configuration file, and the sha256 of the ``gt_cloud.pcd`` the builds read).

:func:`run_fidelity` runs dynbench's method on the fixture's scans, applies the same 0.05 m rule
to its cleaned map and compares the two verdicts. ``tests/data/fidelity`` holds four fixtures;
docs/fidelity.md has their table.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from dynbench.harness.errors import InputError, MethodError

#: The benchmark's rule: a ground-truth point with no output point within this distance is removed.
MATCH_DISTANCE_M = 0.05
PUBLISHED_FILE = "published.npz"


@dataclass(frozen=True)
class PublishedBuild:
    """How one of dynbench's methods maps onto a published build in ``published.npz``.

    ``presets`` maps the file name of the configuration the published run used (its ``config``
    in the summary) to the dynbench preset that holds the same values; ``None`` means the defaults.
    A configuration file not listed is an error: the comparison would be against other parameters.
    """

    method: str
    build: str
    presets: dict[str, str | None]


#: The seed paper's five reference methods and the published builds they reproduce.
PUBLISHED_BUILDS: dict[str, PublishedBuild] = {
    b.method: b
    for b in (
        PublishedBuild("octomap", "octomap", {}),
        PublishedBuild("octomap_g", "octomapg", {}),
        PublishedBuild("octomap_gf", "octomapfg", {}),
        PublishedBuild("removert", "removert", {"params_kitti.yaml": None, "params_av.yaml": "av2"}),
        PublishedBuild("erasor", "erasor",
                       {"seq_00.yaml": None, "av2.yaml": "av2", "seq_semindoor.yaml": "semi_indoor"}),
        PublishedBuild("dufomap", "dufomap", {}),
        PublishedBuild("beautymap", "beautymap", {"": None, "--dis_range 10 --xy_resolution 0.5 --h_res 0.2": "semi_indoor"}),
    )
}

#: The issue's bar for "reproduces the published build": share of all ground-truth points and of
#: the dynamic ones on which the verdicts agree, in percent, and the largest AA difference.
TARGET_AGREEMENT = 99.5
TARGET_DYNAMIC_AGREEMENT = 99.0
TARGET_AA_DIFFERENCE = 0.3


@dataclass(frozen=True)
class Fixture:
    name: str
    seq_dir: Path
    labels: np.ndarray  # (N,) uint8 ground truth, 1 = dynamic
    gt_xyz: np.ndarray  # (N, 3) float32
    summary: dict
    published_file: Path

    def removed_by(self, build: str) -> np.ndarray:
        """The published build's verdict per ground-truth point (True = removed)."""
        with np.load(self.published_file) as archive:
            key = f"{build}_removed"
            if key not in archive.files:
                raise InputError(f"no verdicts for the published build {build!r} (has: "
                                 f"{', '.join(sorted(archive.files))})", self.published_file)
            packed = archive[key]
        if packed.dtype != np.uint8 or packed.ndim != 1 or len(packed) != (len(self.labels) + 7) // 8:
            raise InputError(f"{key}: {len(packed)} packed bytes of {packed.dtype}, expected "
                             f"{(len(self.labels) + 7) // 8} uint8 for {len(self.labels)} points", self.published_file)
        return np.unpackbits(packed, count=len(self.labels)).astype(bool)

    def published_scores(self, build: str) -> dict:
        try:
            return self.summary["methods"][build]
        except KeyError:
            raise InputError(f"the summary has no entry for the published build {build!r}", self.published_file) from None

    def preset_for(self, published: PublishedBuild) -> str | None:
        """The dynbench preset whose parameters are the configuration this build ran with here."""
        config = self.published_scores(published.build).get("config") or {}
        files = [Path(str(v)).name for v in config.values()]
        if not files:
            return None
        if len(files) > 1 or files[0] not in published.presets:
            raise InputError(f"{published.build} ran with {', '.join(files)}, which no preset of dynbench's "
                             f"{published.method} reproduces (known: {', '.join(published.presets) or 'none'})",
                             self.published_file)
        return published.presets[files[0]]


def load_fixture(folder: str | Path) -> Fixture:
    """Read a fixture: its ground truth and ``published.npz``. Bad files name themselves."""
    from dynbench.datasets.io import read_ground_truth

    folder = Path(folder)
    published_file = folder / PUBLISHED_FILE
    if not published_file.is_file():
        raise InputError(f"not a fidelity fixture: no {PUBLISHED_FILE}", folder)
    try:
        with np.load(published_file) as archive:
            summary = json.loads(str(archive["summary"]))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
        raise InputError(f"cannot read the published verdicts: {err}", published_file) from None
    gt_xyz, labels = read_ground_truth(folder)
    expected = summary.get("gt_points")
    if expected is not None and expected != len(labels):
        raise InputError(f"the summary counts {expected} ground-truth points, the sequence has {len(labels)}",
                         published_file)
    return Fixture(folder.name, folder, labels, gt_xyz, summary, published_file)


def find_fixtures(root: str | Path) -> list[Path]:
    """``root`` itself when it is a fixture, else its sub-folders that are, sorted by name."""
    root = Path(root)
    if (root / PUBLISHED_FILE).is_file():
        return [root]
    if not root.is_dir():
        raise InputError("no such folder of fidelity fixtures", root)
    found = sorted(p for p in root.iterdir() if (p / PUBLISHED_FILE).is_file())
    if not found:
        raise InputError(f"holds no fidelity fixture (a folder with {PUBLISHED_FILE})", root)
    return found


@dataclass(frozen=True)
class Agreement:
    """dynbench's verdicts against the published build's on one fixture."""

    method: str
    fixture: str
    preset: str | None
    points: int
    dynamic_points: int
    agreement: float  # % of all ground-truth points with the same verdict
    dynamic_agreement: float  # % of the dynamic ones
    kept_only_here: int  # points the published build removes and dynbench keeps
    removed_only_here: int  # and the other way round
    sa: float
    da: float
    aa: float
    published_sa: float
    published_da: float
    published_aa: float
    wall_s: float | None = None
    published_wall_s: float | None = None

    @property
    def aa_difference(self) -> float:
        return self.aa - self.published_aa

    @property
    def meets_target(self) -> bool:
        return (self.agreement >= TARGET_AGREEMENT and self.dynamic_agreement >= TARGET_DYNAMIC_AGREEMENT
                and abs(self.aa_difference) <= TARGET_AA_DIFFERENCE)

    def as_dict(self) -> dict:
        return {**asdict(self), "aa_difference": self.aa_difference, "meets_target": self.meets_target}


def scores(removed: np.ndarray, dynamic: np.ndarray) -> tuple[float, float, float]:
    """SA, DA, AA in percent (NaN where a class is empty), as the benchmark computes them."""
    static = ~dynamic
    sa = 100.0 * float(np.mean(~removed[static])) if static.any() else float("nan")
    da = 100.0 * float(np.mean(removed[dynamic])) if dynamic.any() else float("nan")
    return sa, da, float(np.sqrt(sa * da))


def compare(fixture: Fixture, published: PublishedBuild, removed: np.ndarray, *,
            preset: str | None = None, wall_s: float | None = None) -> Agreement:
    """Compare ``removed`` (dynbench's verdict per ground-truth point) with the published build's."""
    if removed.shape != fixture.labels.shape:
        raise ValueError(f"{len(removed)} verdicts for {len(fixture.labels)} ground-truth points")
    theirs = fixture.removed_by(published.build)
    dynamic = fixture.labels.astype(bool)
    same = removed == theirs
    sa, da, aa = scores(removed, dynamic)
    pub = fixture.published_scores(published.build)
    pub_sa, pub_da, pub_aa = scores(theirs, dynamic)
    return Agreement(
        method=published.method, fixture=fixture.name, preset=preset,
        points=len(same), dynamic_points=int(dynamic.sum()),
        agreement=100.0 * float(same.mean()) if len(same) else 100.0,
        dynamic_agreement=100.0 * float(same[dynamic].mean()) if dynamic.any() else 100.0,
        kept_only_here=int(np.count_nonzero(~removed & theirs)),
        removed_only_here=int(np.count_nonzero(removed & ~theirs)),
        sa=sa, da=da, aa=aa, published_sa=pub_sa, published_da=pub_da, published_aa=pub_aa,
        wall_s=wall_s, published_wall_s=pub.get("wall_s"),
    )


def _pcd_copy(fixture: Fixture, work: Path) -> Path:
    """The fixture in DynamicMap PCD, the form the published builds read, checked against the
    sha256 of the ``gt_cloud.pcd`` they read (so both ran on the same bytes)."""
    from dynbench.datasets.convert import convert_sequence
    from dynbench.datasets.io import detect_encoding

    if detect_encoding(fixture.seq_dir) == "pcd":
        seq = fixture.seq_dir
    else:
        seq = convert_sequence(fixture.seq_dir, work / fixture.name, "pcd")
    want = fixture.summary.get("gt_cloud_sha256")
    if want:
        got = hashlib.sha256((seq / "gt_cloud.pcd").read_bytes()).hexdigest()
        if got != want:
            raise InputError(f"its gt_cloud.pcd (sha256 {got[:12]}...) is not the one the published builds read "
                             f"({want[:12]}...)", fixture.seq_dir)
    return seq


def run_fidelity(
    fixture_dirs: Iterable[str | Path],
    methods: Iterable[str] | None = None,
    *,
    out_dir: str | Path | None = None,
    preset: str | None = None,
    on_result: Callable[[Agreement], None] | None = None,
) -> list[Agreement]:
    """Run each method on each fixture (with the preset matching the published run's configuration,
    or ``preset`` for every run) and compare it with its published build.

    Each run's output folder is ``out_dir/<method>/<fixture>`` (a temporary folder when ``out_dir``
    is None). A method that fails raises :class:`MethodError` naming the run.
    """
    from dynbench.adapters.run import run_method
    from dynbench.datasets.array_cache import cleaned_map_points
    from dynbench.harness.registry import get_registry
    from dynbench.harness.transfer import removed_by_cleaned_map

    names = list(methods) if methods is not None else list(PUBLISHED_BUILDS)
    unknown = [m for m in names if m not in PUBLISHED_BUILDS]
    if unknown:
        raise InputError(f"no published build to compare {', '.join(unknown)} with "
                         f"(known: {', '.join(PUBLISHED_BUILDS)})")
    registry = get_registry()
    results: list[Agreement] = []
    with tempfile.TemporaryDirectory(prefix="dynbench-fidelity-") as scratch:
        runs_root = Path(out_dir) if out_dir is not None else Path(scratch) / "runs"
        for fixture_dir in fixture_dirs:
            fixture = load_fixture(fixture_dir)
            seq = _pcd_copy(fixture, Path(scratch))
            for name in names:
                published = PUBLISHED_BUILDS[name]
                chosen = preset if preset is not None else fixture.preset_for(published)
                run_out = runs_root / name / fixture.name
                run = run_method(registry.methods[name], seq, run_out, preset=chosen)
                if not run.ok:
                    raise MethodError(f"{name} on the fidelity fixture {fixture.name}: {run.reason}\n"
                                      f"{run.log_tail}".rstrip(), run_out)
                removed = removed_by_cleaned_map(fixture.gt_xyz, cleaned_map_points(run.output_path),
                                                 MATCH_DISTANCE_M)
                runtime = run.runtime_summary() or {}
                result = compare(fixture, published, removed, preset=chosen, wall_s=runtime.get("wall_s"))
                results.append(result)
                if on_result is not None:
                    on_result(result)
            if seq != fixture.seq_dir:
                shutil.rmtree(seq, ignore_errors=True)
    return results
