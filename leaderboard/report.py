"""The leaderboard page, rendered from a results store: measured tables, figures, and the seed
paper's reported numbers in a table of their own.

The markdown depends only on the store's records (never on where the store is or when it is
rendered), so the same records always give the same page; ``tests/test_leaderboard_sample.py``
checks the committed ``leaderboard/LEADERBOARD.md`` against the committed ``leaderboard/results``.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from dynbench.harness.atomic import atomic_write_text
from dynbench.harness.results.store import PREDICTED_FILE, ResultsStore, slug
from dynbench.leaderboard.table import (
    COLUMNS,
    TABLE_ONE_COLUMNS,
    ProtocolRow,
    RuntimeRow,
    ScoreRow,
    render_protocol_table,
    render_table_one,
    render_table_two,
)

PLOTS_DIR = "plots"
DATASETS_PER_BLOCK = 3
TITLE = "dynbench leaderboard"


@dataclass(frozen=True)
class Selection:
    """The newest record of each (method, dataset) in a store, in display order."""

    records: dict[tuple[str, str], dict[str, Any]]
    datasets: list[str]
    methods: list[str]

    def get(self, method: str, dataset: str) -> dict[str, Any] | None:
        return self.records.get((method, dataset))


def select(records: Sequence[dict[str, Any]], datasets: Sequence[str] | None = None) -> Selection:
    """Per (method, dataset) the record that finished last (a rerun replaces what it shows)."""
    chosen: dict[tuple[str, str], dict[str, Any]] = {}
    for record in records:
        pair = (record["key"]["method"], record["key"]["dataset"])
        best = chosen.get(pair)
        if best is None or (record.get("finished_at") or "", record["key_id"]) > (
            best.get("finished_at") or "", best["key_id"]
        ):
            chosen[pair] = record
    present = sorted({d for _, d in chosen})
    order = [d for d in datasets if d in present] if datasets else present
    chosen = {pair: rec for pair, rec in chosen.items() if pair[1] in order}
    methods = sorted({m for m, _ in chosen})
    return Selection(chosen, order, methods)


def _is_ranked(selection: Selection, method: str) -> bool:
    return any(rec["method"]["ranked"] for (m, _), rec in selection.records.items() if m == method)


def table_one_columns(metric: str) -> tuple[str, ...]:
    """The values Table I shows of ``metric``: the known ones, else its higher-is-better values."""
    if metric in TABLE_ONE_COLUMNS:
        return tuple(TABLE_ONE_COLUMNS[metric])
    from dynbench.harness.errors import InputError
    from dynbench.harness.registry import get_registry

    spec = get_registry().metrics[metric]  # an unknown name is refused with the known ones
    columns = tuple(k for k, better in spec.higher_is_better.items() if better)
    if not columns:
        raise InputError(f"metric {metric!r} has no higher-is-better values to show in Table I")
    return columns


def _score_rows(selection: Selection, metric: str = "pointwise", columns: Sequence[str] = COLUMNS) -> list[ScoreRow]:
    rows = []
    for (method, dataset), record in selection.records.items():
        values = (record.get("metrics") or {}).get(metric) or {}
        scores = {k: values.get(k) for k in columns} if record["status"] == "ok" else {}
        rows.append(ScoreRow(method, dataset, record["method"]["offline"], record["method"]["ranked"], scores))
    return rows


#: The metrics only the protocol table shows; a store without them renders no protocol table.
_VOXEL_METRICS = ("voxel_prpr", "strict_voxel")


def _protocol_rows(selection: Selection) -> list[ProtocolRow]:
    """The ranked (reference) methods' finished runs that carry a voxel protocol, by dataset."""
    rows = []
    for dataset in selection.datasets:
        for method in selection.methods:
            record = selection.get(method, dataset)
            if record is None or record["status"] != "ok" or not record["method"]["ranked"]:
                continue
            metrics = record.get("metrics") or {}
            if not any(metrics.get(name) for name in _VOXEL_METRICS):
                continue
            rows.append(ProtocolRow(method, dataset, record["method"]["offline"], metrics))
    return rows


def _blocks(items: Sequence[str], size: int) -> list[list[str]]:
    return [list(items[i: i + size]) for i in range(0, len(items), size)] or [[]]


def _runtime_rows(selection: Selection, dataset: str) -> list[RuntimeRow]:
    rows = []
    order = sorted(selection.methods, key=lambda m: (not _is_ranked(selection, m), m))
    for method in order:
        record = selection.get(method, dataset)
        if record is None:
            continue
        runtime = record.get("runtime") or {} if record["status"] == "ok" else {}
        rows.append(RuntimeRow(
            method, record["method"]["offline"], runtime.get("frame_mean_s"), runtime.get("frame_std_s"),
            record["method"]["tunable_parameters"], runtime.get("max_rss_bytes"), record["method"]["ranked"],
        ))
    return rows


def _plot_name(kind: str, dataset: str) -> str:
    return f"{PLOTS_DIR}/{kind}_{slug(dataset)}.png"


def _load_outcome(store: ResultsStore, record: dict[str, Any]) -> dict[str, Any] | None:
    """The run's stored outcome raster (``raster``, ``raster_box``), or ``None`` when the store has
    none for it (a remote run's folder, or a store written before the raster was kept)."""
    import numpy as np

    from dynbench.harness.results.keys import RunKey

    path = store.run_dir(RunKey.from_dict(record["key"])) / PREDICTED_FILE
    try:
        with np.load(io.BytesIO(path.read_bytes())) as data:
            predicted, truth = data["packed"], data["truth_packed"]
            counts = {"TP": int(np.bitwise_count(predicted & truth).sum()),
                      "FP": int(np.bitwise_count(predicted & ~truth).sum()),
                      "FN": int(np.bitwise_count(~predicted & truth).sum())}
            return {"raster": data["raster"], "raster_box": data["raster_box"], "counts": counts}
    except (OSError, KeyError, ValueError):
        return None


def write_plots(store: ResultsStore, selection: Selection, out_dir: Path, *, bev: bool = True) -> dict[str, list[str]]:
    """Write the figures under ``out_dir/plots``; returns which were written, by kind."""
    from dynbench.leaderboard.plots import plot_bev, plot_error_distance

    written: dict[str, list[str]] = {"error_distance": [], "bev": []}
    for dataset in selection.datasets:
        curves = []
        for method in selection.methods:
            record = selection.get(method, dataset)
            if record is None or record["status"] != "ok":
                continue
            error = ((record.get("metrics") or {}).get("error_distance") or {}).get("fn_to_tp")
            curves.append((_label(record), error))
        name = _plot_name("error_distance", dataset)
        plot_error_distance(dataset, curves, out_dir / name)
        written["error_distance"].append(dataset)
        if not bev:
            continue
        # Drawn from what each run stored (its outcome raster): the ground truth is not read.
        panels = []
        for method in selection.methods:
            record = selection.get(method, dataset)
            if record is None or record["status"] != "ok":
                continue
            panels.append((_label(record), _load_outcome(store, record)))
        if not any(outcome is not None for _, outcome in panels):
            continue
        plot_bev(dataset, panels, out_dir / _plot_name("bev", dataset))
        written["bev"].append(dataset)
    return written


def _label(record: dict[str, Any]) -> str:
    return record["method"]["name"] + ("*" if record["method"]["offline"] else "")


def _machines(selection: Selection) -> list[str]:
    seen = {}
    for record in selection.records.values():
        machine = record.get("machine") or {}
        text = (f"{machine.get('cpu_model') or 'unknown CPU'}, {machine.get('cpu_count')} logical CPUs, "
                f"{(machine.get('memory_bytes') or 0) / 2**30:.0f} GiB, {machine.get('os', '')}")
        seen[text] = None
    return sorted(seen)


def render_markdown(
    store: ResultsStore,
    *,
    datasets: Sequence[str] | None = None,
    runtime_dataset: str | None = None,
    plots: dict[str, list[str]] | None = None,
    title: str = TITLE,
    metrics: Sequence[str] = (),
) -> str:
    """The page. ``plots`` says which figures exist (default: all, as :func:`write_plots` makes).

    ``metrics``: further Table I sections, one per metric named (the point-wise one is always
    first and unchanged)."""
    from dynbench.leaderboard.reported import SOURCE, render_reported

    selection = select(store.records(), datasets)
    if plots is None:  # as write_plots makes them: a map for every dataset with a finished run
        with_runs = [d for d in selection.datasets
                     if any(rec["status"] == "ok" for (_, ds), rec in selection.records.items() if ds == d)]
        plots = {"error_distance": list(selection.datasets), "bev": with_runs}
    rows = _score_rows(selection)
    ranked_rows = [r for r in rows if r.ranked]
    sanity_rows = [r for r in rows if not r.ranked]
    versions = sorted({(rec.get("environment") or {}).get("dynbench_version") or "?"
                       for rec in selection.records.values()})
    out = [f"# {title}", ""]
    out.append(
        f"Measured by dynbench {', '.join(versions)}: {len(selection.records)} runs, "
        f"{len(selection.methods)} methods x {len(selection.datasets)} datasets "
        "(the newest record of each pair in the results store). Point-wise scores in % "
        "([docs/metrics.md](../docs/metrics.md)): SA static accuracy, DA dynamic accuracy, "
        "AA = sqrt(SA x DA); best of each column in **bold**; `*` marks offline methods (they need "
        "the whole raw map first). Sanity baselines are listed apart and never ranked."
    )
    out.append("")
    out.append("## Table I: SA / DA / AA per dataset")
    out.append("")
    for block in _blocks(selection.datasets, DATASETS_PER_BLOCK):
        out.append(render_table_one(ranked_rows, block) if ranked_rows else "_no ranked method_\n")
    if sanity_rows:
        out.append("### Sanity baselines (unranked)")
        out.append("")
        for block in _blocks(selection.datasets, DATASETS_PER_BLOCK):
            out.append(render_table_one(sanity_rows, block))
    for metric in metrics:
        if metric == "pointwise":
            continue
        columns = table_one_columns(metric)
        metric_rows = [r for r in _score_rows(selection, metric, columns) if r.ranked]
        out.append(f"## Table I, {metric}: {' / '.join(columns)} per dataset")
        out.append("")
        for block in _blocks(selection.datasets, DATASETS_PER_BLOCK):
            out.append(render_table_one(metric_rows, block, columns=columns) if metric_rows else "_no ranked method_\n")
    runtime_dataset = runtime_dataset or (selection.datasets[0] if selection.datasets else None)
    if runtime_dataset is not None:
        out.append(f"## Table II: runtime on {runtime_dataset}")
        out.append("")
        out.append("Runtime per frame is the method's own (it reports each frame's time), mean ± std "
                   "over the frames; # Parameters counts the tunable ones; peak memory is the "
                   "method process's maximum resident set.")
        out.append("")
        out.append(render_table_two(_runtime_rows(selection, runtime_dataset)))
    failed = [rec for rec in selection.records.values() if rec["status"] != "ok"]
    if failed:
        out.append("## Failed runs")
        out.append("")
        out.append("| Method | Dataset | Status | Reason |")
        out.append("|---|---|---|---|")
        for rec in sorted(failed, key=lambda r: (r["key"]["method"], r["key"]["dataset"])):
            reason = (rec.get("reason") or "").replace("|", "\\|").replace("\n", " ")
            out.append(f"| {rec['key']['method']} | {rec['key']['dataset']} | {rec['status']} | {reason} |")
        out.append("")
    protocol = _protocol_rows(selection)
    if protocol:
        out.append("## Protocol comparison: the same runs, point-wise and voxel-wise")
        out.append("")
        out.append("Each row is one run scored in every protocol of the field "
                   "([docs/metrics.md](../docs/metrics.md)): point-wise SA / DA / AA / HA / F1 on the full "
                   "ground truth (the seed benchmark); ERASOR's voxel-wise preservation / rejection rate "
                   "(0.2 m voxels, matched within 0.173 m); FreeDOM's strict voxel sets (0.2 m); and SA "
                   "counting the static points lost to the output's own resolution as kept. The "
                   "protocols weigh a map differently (points against voxels, and dense regions "
                   "against sparse ones), so their numbers are not comparable with each other.")
        out.append("")
        out.append(render_protocol_table(protocol))
    out.append("## Figures")
    out.append("")
    if plots.get("error_distance"):
        out.append("Where the missed dynamic points are (the seed paper's Fig. 5): the distance from each "
                   "false negative to the nearest true positive, per method.")
        out.append("")
        for dataset in plots["error_distance"]:
            out.append(f"- [{dataset}]({_plot_name('error_distance', dataset)})")
        out.append("")
    if plots.get("bev"):
        out.append("Bird's-eye views of each method's cleaned map: kept static grey, ghosts kept "
                   "(FN) red, dynamic removed (TP) green, static removed (FP) blue.")
        out.append("")
        for dataset in plots["bev"]:
            out.append(f"![{dataset}]({_plot_name('bev', dataset)})")
            out.append("")
    out.append("## Reported in the seed paper (not measured by dynbench)")
    out.append("")
    out.append(f"Copied from {SOURCE}: the real KITTI, Argoverse 2.0 and semi-indoor sequences on the "
               "authors' machine. These figures are **reported, not reproduced**: they are not "
               "comparable with the simulated rows above and are never mixed with them.")
    out.append("")
    out.append(render_reported())
    machines = _machines(selection)
    if machines:
        out.append("## Machine")
        out.append("")
        for machine in machines:
            out.append(f"- {machine}")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def write_leaderboard(
    store: ResultsStore,
    out_md: str | Path,
    *,
    datasets: Sequence[str] | None = None,
    runtime_dataset: str | None = None,
    plots: bool = True,
    bev: bool = True,
    title: str = TITLE,
    metrics: Sequence[str] = (),
) -> str:
    """Render the page to ``out_md`` with its figures in ``plots/`` next to it; returns the markdown."""
    out_md = Path(out_md)
    selection = select(store.records(), datasets)
    written = write_plots(store, selection, out_md.parent, bev=bev) if plots else {"error_distance": [], "bev": []}
    text = render_markdown(store, datasets=datasets, runtime_dataset=runtime_dataset, plots=written, title=title,
                           metrics=metrics)
    atomic_write_text(out_md, text)
    return text


def table_one_markdown(store: ResultsStore, datasets: Sequence[str] | None = None, metric: str = "pointwise") -> str:
    """Table I (ranked rows) alone: what ``make demo`` prints and the README shows; ``metric``
    chooses what it shows (default the point-wise SA / DA / AA)."""
    selection = select(store.records(), datasets)
    columns = table_one_columns(metric)
    ranked = [r for r in _score_rows(selection, metric, columns) if r.ranked]
    return "\n".join(render_table_one(ranked, block, columns=columns)
                     for block in _blocks(selection.datasets, DATASETS_PER_BLOCK))




#: The README's copy of Table I sits between these two markers (``make leaderboard`` rewrites it).
README_TABLE_START = "<!-- leaderboard:table-one:start -->"
README_TABLE_END = "<!-- leaderboard:table-one:end -->"


def with_readme_table(readme: str, table: str) -> str:
    """``readme`` with the text between the Table I markers replaced by ``table``."""
    head, start, rest = readme.partition(README_TABLE_START)
    _, end, tail = rest.partition(README_TABLE_END)
    if not start or not end:
        raise ValueError(f"the README has no {README_TABLE_START} ... {README_TABLE_END} section")
    return f"{head}{start}\n{table.strip()}\n{end}{tail}"


def table_one_section(markdown: str) -> str:
    """The Table I section of a rendered leaderboard page (its heading up to the next ``## ``
    heading): the scores, without runtimes, memory or the machine, which differ between machines."""
    lines = markdown.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.startswith("## Table I:"))
    except StopIteration:
        raise ValueError("no '## Table I:' section in the leaderboard") from None
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
    return "\n".join(lines[start:end]).strip() + "\n"
