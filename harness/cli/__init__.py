"""The ``dynbench`` command line. Each command lives in its own module in this package.

Examples::

    dynbench validate path/to/sequence        # check a sequence, naming every problem
    dynbench eval path/to/sequence out/cleaned_map.pcd
    dynbench convert seq_pcd seq_parquet --to parquet
    dynbench run keep_all path/to/sequence
    dynbench plugins --json
"""

from __future__ import annotations

import importlib
import sys

import click

import dynbench
from dynbench.harness.errors import DynbenchError

#: Modules that each define ``command`` (a click command or group) for the top-level CLI.
COMMAND_MODULES: tuple[str, ...] = (
    "dynbench.harness.cli.plugins_cmd",
    "dynbench.harness.cli.methods_cmd",
    "dynbench.harness.cli.run_cmd",
    "dynbench.harness.cli.demo_cmd",
    "dynbench.harness.cli.convert_cmd",
    "dynbench.harness.cli.validate_cmd",
    "dynbench.harness.cli.datasets_cmd",
    "dynbench.harness.cli.eval_cmd",
    "dynbench.harness.cli.register_cmd",
    "dynbench.harness.cli.unregister_cmd",
    "dynbench.harness.cli.new_method_cmd",
    "dynbench.harness.cli.bench_cmd",
    "dynbench.harness.cli.leaderboard_cmd",
    "dynbench.harness.cli.fidelity_cmd",
)


class DynbenchGroup(click.Group):
    """Turns :class:`DynbenchError` into one ``error:`` line and exit status 1, never a traceback."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except DynbenchError as err:
            click.echo(f"error: {err}", err=True)
            sys.exit(1)


def _native_status() -> str:
    from dynbench.harness.native import native_bin_dir

    where = native_bin_dir()
    return f"native methods: {where}" if where else "native methods: NOT BUILT (reinstall dynbench)"


@click.group(cls=DynbenchGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(
    dynbench.__version__, message=f"dynbench %(version)s", prog_name="dynbench"
)
def cli() -> None:
    """dynbench: run dynamic-point-removal methods on LiDAR map sequences and score them."""


@cli.command("version")
def version_command() -> None:
    """Print the version and where the native method binaries are."""
    click.echo(f"dynbench {dynbench.__version__}")
    click.echo(_native_status())


def build_cli() -> click.Group:
    for module_name in COMMAND_MODULES:
        command = importlib.import_module(module_name).command
        cli.add_command(command)
    from dynbench.harness.registry import call_each_plugin, get_registry

    host = get_registry().host
    call_each_plugin(host, "register_commands", cli=cli)
    for failure in host.failures:
        click.echo(f"warning: plugin {failure.name!r} failed to load: {failure.error}", err=True)
    return cli


def main() -> None:
    build_cli()(prog_name="dynbench")
