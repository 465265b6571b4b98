"""The committed leaderboard is what the code renders from the committed records.

``make leaderboard`` writes ``leaderboard/LEADERBOARD.md``, exports the records it was rendered from to
``leaderboard/results/`` (with the rendering settings in ``leaderboard.json``) and copies Table I into
the README. If this fails after a change to the leaderboard code or the methods, run ``make
leaderboard`` and commit the result. (``make demo`` writes only under ``demo-out/``.)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dynbench.harness.results import ResultsStore
from dynbench.leaderboard.report import (
    README_TABLE_END as END,
    README_TABLE_START as START,
    render_markdown,
    table_one_markdown,
    table_one_section,
    with_readme_table,
)

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "leaderboard" / "results"


def _settings() -> dict:
    return json.loads((SAMPLE / "leaderboard.json").read_text())


def test_the_committed_leaderboard_is_rendered_from_the_committed_records():
    settings = _settings()
    store = ResultsStore(SAMPLE, create=False)
    expected = render_markdown(store, datasets=settings["datasets"], runtime_dataset=settings["runtime_dataset"])
    assert (ROOT / "leaderboard" / "LEADERBOARD.md").read_text() == expected
    for line in expected.splitlines():  # every linked figure is committed too
        if "(plots/" in line:
            assert (ROOT / "leaderboard" / line.split("(", 1)[1].split(")", 1)[0]).is_file(), line


def test_the_readme_sample_is_table_one_of_the_committed_records():
    readme = (ROOT / "README.md").read_text()
    sample = readme.split(START, 1)[1].split(END, 1)[0].strip()
    store = ResultsStore(SAMPLE, create=False)
    assert sample == table_one_markdown(store, _settings()["datasets"]).strip()


def test_the_readme_table_is_replaced_between_its_markers_only():
    readme = f"intro\n{START}\n| old |\n{END}\noutro\n"
    assert with_readme_table(readme, "| new |\n") == f"intro\n{START}\n| new |\n{END}\noutro\n"
    with pytest.raises(ValueError, match="no <!-- leaderboard:table-one:start -->"):
        with_readme_table("no markers here", "| new |")


def test_table_one_section_is_the_scores_without_runtimes():
    page = (ROOT / "leaderboard" / "LEADERBOARD.md").read_text()
    section = table_one_section(page)
    assert section.startswith("## Table I:") and "## Table II" not in section
    assert "| erasor* |" in section and "Runtime" not in section
    changed = page.replace("## Table I:", "## Table I:\n\n| extra row |", 1)
    assert table_one_section(changed) != section


def test_demo_writes_only_under_its_out_folder(tmp_path):
    """`make demo` must leave a checkout clean: everything it writes is under --out."""
    env = {**os.environ, "DYNBENCH_CACHE_DIR": str(tmp_path / "cache")}
    work = tmp_path / "checkout"
    work.mkdir()
    (work / "README.md").write_text(f"{START}\n{END}\n")
    done = subprocess.run([str(Path(sys.executable).with_name("dynbench")), "demo", "--out", "demo-out", "--quiet",
                           "--datasets", "synthetic/failure-tree-pedestrians", "--methods", "keep_all,oracle"],
                          cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in work.iterdir()) == ["README.md", "demo-out"]
    assert (work / "README.md").read_text() == f"{START}\n{END}\n"
    assert (work / "demo-out" / "LEADERBOARD.md").is_file()
    assert "| Methods |" in done.stdout


SEED_PAPER_METHODS = ("octomap", "octomap_g", "octomap_gf", "removert", "erasor")


def _committed_scores() -> dict[tuple[str, str], dict]:
    from dynbench.leaderboard.report import select

    selection = select(ResultsStore(SAMPLE, create=False).records(), _settings()["datasets"])
    return {pair: rec["metrics"]["pointwise"] for pair, rec in selection.records.items() if rec["status"] == "ok"}


def kitti_pattern_failures(got: dict[str, dict]) -> set[str]:
    """The clauses of the seed paper's KITTI 00 pattern (its Table I) that ``got`` (method ->
    pointwise scores) does not show: Octomap removes most dynamic points but also static ones that
    ground filtering saves, Removert keeps the most static points and removes the fewest dynamic
    ones, and ERASOR's DA is above its SA (it removes aggressively)."""
    clauses = {
        "octomap DA >= 85": got["octomap"]["DA"] >= 85.0,
        "octomap SA < octomap_g SA": got["octomap"]["SA"] < got["octomap_g"]["SA"],
        "removert highest SA": max(got, key=lambda m: got[m]["SA"]) == "removert",
        "removert lowest DA": min(got, key=lambda m: got[m]["DA"]) == "removert",
        "erasor DA > SA": got["erasor"]["DA"] > got["erasor"]["SA"],
    }
    return {name for name, shown in clauses.items() if not shown}


def test_the_pattern_check_names_each_clause_that_fails():
    urban = {"octomap": (79.72, 89.30), "octomap_g": (95.04, 88.74), "octomap_gf": (95.04, 88.74),
             "removert": (98.91, 41.23), "erasor": (67.26, 92.40)}  # kitti-urban, generator version 4
    got = {m: {"SA": sa, "DA": da} for m, (sa, da) in urban.items()}
    assert kitti_pattern_failures(got) == set()
    got["erasor"] = {"SA": 99.5, "DA": 40.0}
    assert kitti_pattern_failures(got) == {"removert highest SA", "removert lowest DA", "erasor DA > SA"}


@pytest.mark.parametrize("dataset, not_shown", [
    ("synthetic/kitti-urban", set()),
    # 12 consecutive 10 Hz sweeps are what the demo's time allows; the cars of the last sweeps stay
    # in the occupancy maps and ERASOR gets 3 queries. At 141 sweeps both clauses hold
    # (docs/simulator.md, "kitti-highway: consecutive sweeps and a real cross-fall").
    ("synthetic/kitti-highway", {"octomap DA >= 85", "erasor DA > SA"}),
])
def test_committed_table_one_shows_the_published_kitti_pattern(dataset, not_shown):
    """The suite's KITTI-like presets show the seed paper's KITTI pattern with the published
    methods, each clause the preset does not show named here and measured in docs/simulator.md
    (so a change that makes it show one, or lose one, fails until both are updated)."""
    scores = _committed_scores()
    got = {m: scores[(m, dataset)] for m in SEED_PAPER_METHODS}
    assert kitti_pattern_failures(got) == not_shown, got
