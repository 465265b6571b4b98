"""The install maps every folder into the ``dynbench`` namespace and leaks no top-level names."""

from __future__ import annotations

import subprocess
import sys

import dynbench


def test_no_top_level_datasets_harness_or_plugins_module():
    probe = (
        "import importlib.util, json;"
        "print(json.dumps({n: importlib.util.find_spec(n) is not None for n in"
        " ('datasets', 'harness', 'plugins', 'adapters', 'leaderboard')}))"
    )
    # From / so that no source folder is on sys.path by accident.
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd="/", check=True)
    assert out.stdout.strip() == (
        '{"datasets": false, "harness": false, "plugins": false, "adapters": false, "leaderboard": false}'
    )


def test_subpackages_live_under_dynbench_and_the_cli_reports_the_native_build():
    import dynbench.adapters
    import dynbench.datasets
    import dynbench.harness
    import dynbench.leaderboard
    import dynbench.plugins

    assert dynbench.hookimpl.project_name == "dynbench"
    result = subprocess.run([sys.executable, "-m", "dynbench", "version"], capture_output=True, text=True,
                            cwd="/", check=True)
    assert result.stdout.splitlines()[0] == f"dynbench {dynbench.__version__}"
    assert "native methods: /" in result.stdout and "NOT BUILT" not in result.stdout


def _declared_minimum_python() -> tuple[int, int]:
    import re
    import tomllib
    from pathlib import Path

    pyproject = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    match = re.fullmatch(r">=\s*3\.(\d+)", pyproject["project"]["requires-python"])
    assert match, "requires-python must be a plain lower bound, >=3.N"
    return 3, int(match.group(1))


#: Standard-library modules and the Python version that added them, for the ones the project could
#: reach for (tomllib is what broke the 3.10 declaration before).
STDLIB_ADDED = {"tomllib": (3, 11), "zoneinfo": (3, 9), "graphlib": (3, 9)}


def test_the_code_runs_on_the_declared_minimum_python():
    """Every module of the package, the tests and the examples parses as the declared minimum's
    grammar and imports no standard module that came later; CI runs that minimum (3.11)."""
    import ast
    from pathlib import Path

    minimum = _declared_minimum_python()
    assert sys.version_info[:2] >= minimum
    root = Path(__file__).parents[1]
    folders = ("src", "harness", "datasets", "plugins", "adapters", "leaderboard", "tests", "examples")
    files = [p for folder in folders for p in (root / folder).rglob("*.py")]
    assert len(files) > 100
    for path in files:
        tree = ast.parse(path.read_text(), str(path), feature_version=minimum)
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
                [node.module] if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 else [])
            for name in names:
                added = STDLIB_ADDED.get(name.split(".")[0])
                assert added is None or added <= minimum, f"{path}: imports {name}, new in {added}"
