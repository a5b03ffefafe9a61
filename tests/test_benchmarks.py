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
