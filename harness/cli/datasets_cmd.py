"""``dynbench datasets``: list the simulator's presets, generate a sequence, draw a map."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

FORMATS = ("pcd", "parquet", "semantickitti", "av2")


@click.group("datasets")
def command() -> None:
    """Datasets: simulated presets (list, make, show) and real data (fetch, convert, import).

    \b
    Examples:
      dynbench datasets list
      dynbench datasets make kitti-urban --out data/kitti-urban --seed 1
      dynbench datasets make av2-city --out data/av2 --format av2 --scale full
      dynbench datasets show data/kitti-urban --out map.png
      dynbench datasets fetch kitti-00 --dir data
      dynbench datasets convert semantickitti kitti/sequences/05 --frames 05 --out data/kitti-05
      dynbench datasets import scans/ --poses poses_tum.txt --out data/mine
    """


@command.command("list")
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
def list_command(as_json: bool) -> None:
    """List the simulator presets with their sensors and sizes."""
    from dynbench.datasets.simulator.presets import PRESETS

    rows = [
        {
            "name": p.name,
            "dataset": f"synthetic/{p.name}",
            "sensors": [f"{m.name} ({m.model.name})" for m in p.rig],
            "frames_default": p.default.frames * len(p.rig),
            "frames_full": p.full.frames * len(p.rig),
            "description": p.description,
        }
        for p in PRESETS.values()
    ]
    if as_json:
        click.echo(json.dumps(rows, indent=2))
        return
    for r in rows:
        click.echo(f"{r['name']:26s} {', '.join(r['sensors'])}; frames {r['frames_default']} (full {r['frames_full']})")
        click.echo(f"{'':26s} {r['description']}")


@command.command("make")
@click.argument("preset")
@click.option("--out", "out_dir", required=True, type=click.Path(path_type=Path), help="Folder to write.")
@click.option("--seed", default=0, show_default=True, help="Scene and noise seed.")
@click.option("--frames", type=click.IntRange(min=1), default=None, help="Sweeps per sensor (default: the scale's).")
@click.option("--scale", type=click.Choice(["default", "quick", "full"]), default="default", show_default=True,
              help="default: the real scan geometry, a few sweeps (the leaderboard's suite); quick: fewer "
                   "points for tests (thinned azimuth); full: KITTI-00-sized (141 sweeps).")
@click.option("--duration", "duration_s", type=click.FloatRange(min=0.0), default=None,
              help="Scene time (s) the sweeps span, from the start (default: the preset's 14 s, or, for a "
                   "scale with a sweep period such as kitti-highway's default, consecutive sweeps that far "
                   "apart); --frames 30 --duration 2.9 is 30 consecutive sweeps at 10 Hz.")
@click.option("--format", "fmt", type=click.Choice(FORMATS), default="pcd", show_default=True)
@click.option("--pose-noise", type=click.Choice(["none", "slam"]), default="none", show_default=True,
              help="slam: report poses with SLAM-like drift and jitter.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output folder.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def make_command(preset, out_dir, seed, frames, scale, duration_s, fmt, pose_noise, overwrite, quiet) -> None:
    """Generate a simulated sequence of PRESET into --out."""
    from dynbench.datasets.io import write_sequence
    from dynbench.datasets.simulator.generate import simulate, sweep_times
    from dynbench.datasets.simulator.presets import PRESETS
    from dynbench.harness.errors import InputError

    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r} (known: {', '.join(PRESETS)})")
    if out_dir.exists() and not overwrite:
        raise InputError("already exists (pass --overwrite to replace it)", out_dir)
    try:
        total = len(sweep_times(PRESETS[preset], scale, frames, duration_s))
    except ValueError as err:
        raise InputError(str(err)) from None
    if quiet:
        sim = simulate(preset, seed, scale, frames, pose_noise, duration_s=duration_s)
    else:
        with click.progressbar(length=total, label=f"simulating {preset}", file=sys.stderr) as bar:
            sim = simulate(preset, seed, scale, frames, pose_noise, progress=bar.update, duration_s=duration_s)
    if fmt in ("pcd", "parquet"):
        write_sequence(sim.sequence, out_dir, encoding=fmt, pcd_data="binary" if fmt == "pcd" else None, overwrite=overwrite)
    elif fmt == "semantickitti":
        from dynbench.datasets.simulator.semantickitti import export_semantickitti

        try:
            export_semantickitti(sim, out_dir, overwrite=overwrite)
        except ValueError as err:
            raise InputError(str(err)) from None
    else:
        from dynbench.datasets.simulator.av2 import export_av2

        export_av2(sim, out_dir, overwrite=overwrite)
    seq = sim.sequence
    if not quiet:
        click.echo(f"wrote {out_dir} ({fmt}): {seq.num_frames} frames, {seq.num_points} points, "
                   f"{100.0 * float(seq.labels.mean()):.2f} % dynamic")


@command.command("show")
@click.argument("seq_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "out_png", required=True, type=click.Path(path_type=Path), help="PNG to write.")
def show_command(seq_dir: Path, out_png: Path) -> None:
    """Draw a bird's-eye view of a sequence's map (dynamic points in red) to --out."""
    from dynbench.datasets.io import read_sequence
    from dynbench.datasets.simulator.bev import render_bev

    seq = read_sequence(seq_dir)
    render_bev(seq, out_png, title=None if "preset" in seq.metadata else f"{seq_dir.name}: {seq.num_frames} frames")
    click.echo(f"wrote {out_png}")


# --------------------------------------------------------------------------------------------
# real data: fetch the published sequences, convert SemanticKITTI / Argoverse 2, import scans


class _DownloadBar:
    """A click progress bar on stderr, created once the total size is known."""

    def __init__(self, label: str, quiet: bool):
        self.label, self.quiet, self.bar, self.done = label, quiet, None, 0

    def __call__(self, done: int, total: int | None) -> None:
        if self.quiet:
            return
        if self.bar is None:
            self.bar = click.progressbar(length=total or 0, label=self.label, file=sys.stderr,
                                         show_pos=False, show_percent=bool(total))
            self.bar.__enter__()
            self.done = 0
        if done < self.done:  # restarted from zero
            self.bar.pos = 0
            self.done = 0
        self.bar.update(done - self.done)
        self.done = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None


def _print_report(report, quiet: bool) -> None:
    if report is None:
        return
    if report.ok:
        click.echo(f"validate: ok ({report.frames} scans, {report.points} points)")
        return
    click.echo(f"validate: {len(report.problems)} problem(s) in {report.sequence}:", err=True)
    for problem in report.problems[:20]:
        click.echo(f"  {problem}", err=True)


@command.command("fetch")
@click.argument("name", required=False)
@click.option("--dir", "dest", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where datasets go (default: $DYNBENCH_CACHE_DIR/datasets).")
@click.option("--base-url", default=None, help="Mirror or test server instead of https://zenodo.org "
              "(also $DYNBENCH_DATASETS_URL); paths under it are Zenodo's.")
@click.option("--retries", type=click.IntRange(min=0), default=4, show_default=True)
@click.option("--keep-archive", is_flag=True, help="Keep the downloaded zip next to the data.")
@click.option("--list", "list_only", is_flag=True, help="List the catalogue and exit.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON for scripts.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
def fetch_command(name, dest, base_url, retries, keep_archive, list_only, as_json, quiet) -> None:
    """Download a published benchmark sequence NAME, verify it, unpack it, validate it.

    Downloads resume (HTTP Range) and retry with backoff; the archive is checked against the
    publisher's MD5 and size, and against the sha256 pinned by the first download in
    DIR/datasets.lock.json; it is unpacked safely (no paths outside DIR, no links, bounded size)
    into DIR/NAME. Exit status 1 when the sequence has validation problems (it is kept).

    \b
    Examples:
      dynbench datasets fetch --list
      dynbench datasets fetch kitti-00 --dir data
      dynbench validate data/kitti-00
    """
    from dynbench.datasets.catalogue import CATALOGUE
    from dynbench.datasets.fetch import fetch_dataset
    from dynbench.harness.errors import InputError

    if list_only or name is None:
        rows = [{"name": e.name, "file": e.file, "url": e.url(), "frames": e.frames, "sensor": e.sensor,
                 "size": e.size_text, "labelled": e.labelled, "licence": e.licence, "description": e.description}
                for e in CATALOGUE.values()]
        if as_json:
            click.echo(json.dumps({"datasets": rows, "citation": next(iter(CATALOGUE.values())).citation}, indent=2))
        else:
            for r in rows:
                gt = "ground truth" if r["labelled"] else "no ground truth"
                click.echo(f"{r['name']:12s} {r['file']:14s} {r['frames']:5d} frames  {r['size']:>9s}  {r['sensor']}; {gt}")
            click.echo(f"cite: {next(iter(CATALOGUE.values())).citation}")
        if name is None and not list_only:
            raise InputError("give a dataset NAME to fetch (see the list above)")
        return
    bar = _DownloadBar(f"fetching {name}", quiet or as_json)
    try:
        result = fetch_dataset(name, dest, base_url=base_url, progress=bar, retries=retries,
                               keep_archive=keep_archive, log=lambda m: click.echo(f"note: {m}", err=True))
    finally:
        bar.close()
    report = result.report
    if as_json:
        click.echo(json.dumps({"name": name, "path": str(result.path), "sha256": result.sha256,
                               "verified_by": result.verified_by, "already_present": result.already_present,
                               "validation": report.to_dict() if report is not None else None}, indent=2))
    else:
        if result.already_present:
            click.echo(f"{name}: already at {result.path}")
        else:
            click.echo(f"{name}: {result.path} (sha256 {result.sha256})")
            for check in result.verified_by:
                click.echo(f"  verified: {check}")
        _print_report(report, quiet)
    sys.exit(0 if report is None or report.ok else 1)


@command.group("convert")
def convert_group() -> None:
    """Convert a published dataset's own layout into a dynbench sequence.

    \b
    Examples:
      dynbench datasets convert semantickitti kitti/sequences/00 --frames 00 --out data/kitti-00
      dynbench datasets convert av2 av2/sensor/val/<log_id> --out data/av2-log
    """


def _progress(label: str, length: int, quiet: bool):
    if quiet:
        return None, None
    bar = click.progressbar(length=length, label=label, file=sys.stderr)
    bar.__enter__()
    return bar, bar.update


def _finish(seq, source, out_dir, fmt, overwrite, quiet, bar) -> None:
    from dynbench.datasets.io import write_sequence

    if bar is not None:
        bar.__exit__(None, None, None)
    # the converters already refused what validate would flag; the write is atomic
    write_sequence(seq, out_dir, fmt, pcd_data="binary" if fmt == "pcd" else None, overwrite=overwrite)
    if not quiet:
        dyn = f", {100.0 * float(seq.labels.mean()):.2f} % dynamic" if seq.labels is not None and len(seq.labels) else ""
        click.echo(f"wrote {out_dir} ({fmt}): {seq.num_frames} frames, {seq.num_points} points{dyn}")


_out_option = click.option("--out", "out_dir", required=True, type=click.Path(path_type=Path), help="Folder to write.")
_format_option = click.option("--format", "fmt", type=click.Choice(["pcd", "parquet"]), default="pcd", show_default=True)
_overwrite_option = click.option("--overwrite", is_flag=True, help="Replace an existing output folder.")
_quiet_option = click.option("--quiet", is_flag=True, help="No progress bar.")


@convert_group.command("semantickitti")
@click.argument("seq_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--frames", default="all", show_default=True,
              help="A:B (inclusive), all, or a benchmark sequence name (00 = 4390:4530, 05 = 2350:2670, "
                   "01 = 150:250, 02 = 860:950, 07 = 630:820).")
@click.option("--dynamic", type=click.Choice(["moving-now", "moves-ever"]), default="moving-now", show_default=True,
              help="moving-now: SemanticKITTI's moving classes in each scan (the benchmark's ground truth); "
                   "moves-ever: every point of an instance that moves in some scan of the range.")
@_out_option
@_format_option
@_overwrite_option
@_quiet_option
def convert_semantickitti_command(seq_dir, frames, dynamic, out_dir, fmt, overwrite, quiet) -> None:
    """Convert a SemanticKITTI sequence folder SEQ_DIR (velodyne/, labels/, poses.txt, calib.txt)
    as the benchmark extracted it: moving classes 252-259 dynamic, unlabeled/outlier points within
    3 m (the ego vehicle) dynamic, points at 50 m or more dropped, poses inv(Tr) P Tr."""
    from dynbench.datasets.converters.semantickitti import BENCHMARK_FRAMES, convert_semantickitti
    from dynbench.datasets.converters.common import parse_frame_range
    from dynbench.harness.errors import InputError

    if out_dir.exists() and not overwrite:
        raise InputError("already exists (pass --overwrite to replace it)", out_dir)
    span = parse_frame_range(frames, BENCHMARK_FRAMES)
    n = len([p for p in (seq_dir / "velodyne").glob("*.bin") if p.stem.isdigit()
             and (span is None or span[0] <= int(p.stem) <= span[1])]) if (seq_dir / "velodyne").is_dir() else 0
    bar, update = _progress("converting", n, quiet)
    seq = convert_semantickitti(seq_dir, span, dynamic, progress=update)
    _finish(seq, seq_dir, out_dir, fmt, overwrite, quiet, bar)


@convert_group.command("av2")
@click.argument("log_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--speed-threshold", type=float, default=0.5, show_default=True,
              help="m/s: a track faster than this (over 1 s) at some time is dynamic.")
@_out_option
@_format_option
@_overwrite_option
@_quiet_option
def convert_av2_command(log_dir, speed_threshold, out_dir, fmt, overwrite, quiet) -> None:
    """Convert an Argoverse 2 sensor log LOG_DIR: each lidar of each sweep becomes a frame in the
    world frame with its own origin, shifted so the first ego pose is at the origin; points in
    the cuboids of moving tracks are dynamic."""
    from dynbench.datasets.converters.av2 import convert_av2
    from dynbench.harness.errors import InputError

    if out_dir.exists() and not overwrite:
        raise InputError("already exists (pass --overwrite to replace it)", out_dir)
    n = len(list((log_dir / "sensors" / "lidar").glob("*.feather")))
    bar, update = _progress("converting", n, quiet)
    seq = convert_av2(log_dir, speed_threshold=speed_threshold, progress=update)
    _finish(seq, log_dir, out_dir, fmt, overwrite, quiet, bar)


@command.command("import")
@click.argument("scans_dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--poses", "poses", multiple=True, type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="KITTI (3x4 a line) or TUM (t tx ty tz qx qy qz qw) poses, one per scan; one --poses per SCANS_DIR.")
@click.option("--frame", type=click.Choice(["sensor", "world"]), default="sensor", show_default=True,
              help="sensor: scans in the sensor frame, moved by their pose; world: already registered, "
                   "the pose (or the PCD VIEWPOINT) is only the origin.")
@click.option("--extrinsic", multiple=True,
              help="'tx ty tz qw qx qy qz': the sensor's pose on the body whose poses are given (one per SCANS_DIR).")
@click.option("--drop-origin-points", is_flag=True,
              help="Drop points exactly at the sensor origin (pose markers, invalid returns) instead of refusing.")
@_out_option
@_format_option
@_overwrite_option
@_quiet_option
def import_command(scans_dirs, poses, frame, extrinsic, drop_origin_points, out_dir, fmt, overwrite, quiet) -> None:
    """Import a folder of scans (PCD, PLY or KITTI .bin) plus a poses file as a sequence.

    Give several SCANS_DIR (each with its --poses) for several sensors on one rig: each keeps
    its own origin. A 'label' field (0/1) in the scans becomes the ground truth.

    \b
    Examples:
      dynbench datasets import kiss_icp/scans --poses kiss_icp/scans_poses_kitti.txt --out data/mine
      dynbench datasets import fastlio/pcd --poses fastlio/poses_tum.txt --frame world --out data/mine
      dynbench datasets import rig/front rig/rear --poses front.txt --poses rear.txt --out data/rig
    """
    from dynbench.datasets.converters.import_scans import ScanSource, import_scans, parse_pose_text, scan_files
    from dynbench.harness.errors import InputError

    if out_dir.exists() and not overwrite:
        raise InputError("already exists (pass --overwrite to replace it)", out_dir)
    if poses and len(poses) != len(scans_dirs):
        raise InputError(f"{len(scans_dirs)} scans folders but {len(poses)} --poses: give one per folder")
    if extrinsic and len(extrinsic) != len(scans_dirs):
        raise InputError(f"{len(scans_dirs)} scans folders but {len(extrinsic)} --extrinsic: give one per folder")
    sources = [ScanSource(d, poses[i] if poses else None, parse_pose_text(extrinsic[i]) if extrinsic else None)
               for i, d in enumerate(scans_dirs)]
    n = sum(len(scan_files(d)) for d in scans_dirs)
    bar, update = _progress("importing", n, quiet)
    seq = import_scans(sources, frame, drop_origin_points, progress=update)
    _finish(seq, scans_dirs[0], out_dir, fmt, overwrite, quiet, bar)
