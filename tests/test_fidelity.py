"""Fidelity: each reference method against its published build's verdict on every ground-truth point.

The fixtures (tests/data/fidelity, README there) were run by the published builds of the DynamicMap
benchmark; ``published.npz`` holds those builds' verdicts. The end-to-end test runs dynbench's seven
reference methods with their default parameters (the preset matching the published run's
configuration file where it used another one) on all four fixtures, as ``dynbench fidelity`` does.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from dynbench.harness.errors import InputError
from dynbench.harness.fidelity import (
    PUBLISHED_BUILDS,
    TARGET_AA_DIFFERENCE,
    TARGET_AGREEMENT,
    TARGET_DYNAMIC_AGREEMENT,
    compare,
    find_fixtures,
    load_fixture,
    run_fidelity,
)

FIXTURES = Path(__file__).parent / "data" / "fidelity"
FIXTURE_NAMES = ("av2-city", "failure-sloped-ground", "kitti-urban-full6", "semi-indoor")
REFERENCE_METHODS = ("octomap", "octomap_g", "octomap_gf", "removert", "erasor", "dufomap", "beautymap")


def _fake_fixture(tmp_path: Path, labels: np.ndarray, verdicts: dict[str, np.ndarray], config=None):
    """A fixture folder with only what :func:`compare` reads (labels and the published verdicts)."""
    from dynbench.harness.fidelity import Fixture

    summary = {"gt_points": len(labels), "methods": {b: {"wall_s": 1.0, "config": config or {}} for b in verdicts}}
    published = tmp_path / "published.npz"
    np.savez(published, summary=json.dumps(summary),
             **{f"{b}_removed": np.packbits(v) for b, v in verdicts.items()})
    return Fixture("fake", tmp_path, labels.astype(np.uint8), np.zeros((len(labels), 3), np.float32), summary, published)


def test_compare_counts_agreement_per_point_and_on_dynamic_points(tmp_path):
    labels = np.array([0, 0, 0, 0, 0, 0, 1, 1, 1, 1], bool)
    theirs = np.array([0, 0, 0, 1, 0, 0, 1, 1, 0, 0], bool)
    ours = np.array([0, 0, 1, 1, 0, 0, 1, 0, 0, 0], bool)  # one static and one dynamic point differ
    fixture = _fake_fixture(tmp_path, labels, {"removert": theirs})
    r = compare(fixture, PUBLISHED_BUILDS["removert"], ours)
    assert r.agreement == pytest.approx(80.0)
    assert r.dynamic_agreement == pytest.approx(75.0)
    assert (r.kept_only_here, r.removed_only_here) == (1, 1)
    # ours: 4 of 6 static kept, 1 of 4 dynamic removed; theirs: 5 of 6 kept, 2 of 4 removed
    assert (r.sa, r.da) == (pytest.approx(400 / 6), pytest.approx(25.0))
    assert (r.published_sa, r.published_da) == (pytest.approx(500 / 6), pytest.approx(50.0))
    assert r.aa == pytest.approx(np.sqrt(400 / 6 * 25.0))
    assert not r.meets_target


def test_identical_verdicts_meet_the_target(tmp_path):
    labels = np.r_[np.zeros(900, bool), np.ones(100, bool)]
    theirs = np.random.default_rng(0).uniform(size=1000) < 0.3
    r = compare(_fake_fixture(tmp_path, labels, {"erasor": theirs}), PUBLISHED_BUILDS["erasor"], theirs.copy())
    assert (r.agreement, r.dynamic_agreement, r.aa_difference) == (100.0, 100.0, 0.0)
    assert r.meets_target


def test_the_published_configuration_file_picks_the_preset(tmp_path):
    labels = np.zeros(8, bool)
    cfg = {"ERASOR_CFG": "/anchors/DynamicMap_Benchmark/methods/ERASOR/config/seq_semindoor.yaml"}
    fixture = _fake_fixture(tmp_path, labels, {"erasor": labels}, cfg)
    assert fixture.preset_for(PUBLISHED_BUILDS["erasor"]) == "semi_indoor"
    with pytest.raises(InputError, match="no entry for the published build 'octomap'"):
        fixture.preset_for(PUBLISHED_BUILDS["octomap"])
    no_config = _fake_fixture(tmp_path, labels, {"octomap": labels})
    assert no_config.preset_for(PUBLISHED_BUILDS["octomap"]) is None
    unknown = _fake_fixture(tmp_path, labels, {"removert": labels}, {"REMOVERT_CFG": "/x/params_mine.yaml"})
    with pytest.raises(InputError, match="params_mine.yaml"):
        unknown.preset_for(PUBLISHED_BUILDS["removert"])


def test_a_build_missing_from_the_archive_is_an_error_naming_the_file(tmp_path):
    fixture = _fake_fixture(tmp_path, np.zeros(8, bool), {"erasor": np.zeros(8, bool)})
    with pytest.raises(InputError, match="published.npz.*octomapg"):
        compare(fixture, PUBLISHED_BUILDS["octomap_g"], np.zeros(8, bool))


def test_bad_fixture_folders_are_refused_naming_the_file(tmp_path):
    with pytest.raises(InputError, match="no published.npz"):
        load_fixture(tmp_path)
    with pytest.raises(InputError, match="no fidelity fixture"):
        find_fixtures(tmp_path)
    (tmp_path / "published.npz").write_bytes(b"not a zip archive")
    with pytest.raises(InputError, match="published.npz: cannot read"):
        load_fixture(tmp_path)


def test_a_sequence_that_is_not_the_one_the_builds_read_is_refused(tmp_path):
    copy = tmp_path / "semi-indoor"
    shutil.copytree(FIXTURES / "semi-indoor", copy)
    with np.load(copy / "published.npz") as archive:
        arrays = {k: archive[k] for k in archive.files}
    summary = json.loads(str(arrays["summary"]))
    summary["gt_cloud_sha256"] = "0" * 64
    arrays["summary"] = np.array(json.dumps(summary))
    np.savez(copy / "published.npz", **arrays)
    with pytest.raises(InputError, match="not the one the published builds read"):
        run_fidelity([copy], ["removert"])


def test_the_shipped_fixtures_are_all_found():
    assert [p.name for p in find_fixtures(FIXTURES)] == list(FIXTURE_NAMES)


@pytest.fixture(scope="module")
def fidelity_results():
    """Every reference method on every fixture, once (about a minute on 2 cores)."""
    results = run_fidelity(find_fixtures(FIXTURES), REFERENCE_METHODS)
    return {(r.method, r.fixture): r for r in results}


@pytest.mark.parametrize("fixture", FIXTURE_NAMES)
@pytest.mark.parametrize("method", REFERENCE_METHODS)
def test_reference_method_reproduces_the_published_build(fidelity_results, method, fixture):
    r = fidelity_results[(method, fixture)]
    assert r.agreement >= TARGET_AGREEMENT, r
    assert r.dynamic_agreement >= TARGET_DYNAMIC_AGREEMENT, r
    assert abs(r.aa_difference) <= TARGET_AA_DIFFERENCE, r
