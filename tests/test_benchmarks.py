"""Every script under benchmarks/ starts and answers --help (issue 33 part 4: dem_length.py had stopped
starting, importing two names that had left dem_column.py, and nothing noticed)."""

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(p for p in BENCHMARKS.iterdir() if p.suffix in (".py", ".sh"))


def test_the_benchmarks_are_found():
    assert len(SCRIPTS) >= 10 and any(p.name == "dem_length.py" for p in SCRIPTS)


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.name for p in SCRIPTS])
def test_every_benchmark_answers_help(script):
    command = [sys.executable, str(script)] if script.suffix == ".py" else ["bash", str(script)]
    result = subprocess.run([*command, "--help"], capture_output=True, text=True, timeout=120, cwd=BENCHMARKS)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "usage" in result.stdout.lower() or len(result.stdout.splitlines()) >= 3


def report_names(path):
    """The names a script takes from bedarmor.report (`from bedarmor.report... import a, b`, or the module
    itself), by its syntax tree."""
    import ast

    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("bedarmor.report"):
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names if a.name.startswith("bedarmor.report")}
    return names


def test_the_benchmarks_take_at_most_five_names_from_the_report():
    """Issue 33 part 4: benchmarks are protocols over the CLI and the public API (a rule's operating
    characteristics may take the rules themselves)."""
    taken = set().union(*(report_names(p) for p in SCRIPTS if p.suffix == ".py"))
    assert len(taken) <= 5, sorted(taken)


def test_the_column_protocol_writes_a_study_the_cli_lists(tmp_path):
    sys.path.insert(0, str(BENCHMARKS))
    import dem_column

    spec = tmp_path / "spec.toml"
    spec.write_text(dem_column.spec_text("tiny", 7))
    command = dem_column.study_command(spec, tmp_path / "study")
    result = subprocess.run([*command, "--list"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.split() == ["u_top_0.05-seed_7", "u_top_0.08-seed_7"]
