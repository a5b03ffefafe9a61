"""The README's findings table is the committed claims' (issue 33 part 5)."""

import subprocess
import sys
from pathlib import Path

import pandas as pd

from bedarmor.report.findings import FINDINGS, FINDINGS_BEGIN, FINDINGS_END, findings, one_line, with_findings

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_findings_are_the_committed_claims():
    text = (ROOT / "README.md").read_text()
    assert with_findings(text, ROOT) == text, "run: python scripts/findings.py"
    check = subprocess.run([sys.executable, str(ROOT / "scripts" / "findings.py"), "--check"], timeout=60)
    assert check.returncode == 0


def test_every_committed_claim_has_a_row_with_its_verdict():
    table = findings(ROOT)
    expected = sum(len(pd.read_csv(ROOT / path)) for _, path in FINDINGS)
    assert len(table) == expected and set(table["verdict"]) <= {"yes", "NO", "not judged"}
    block = (ROOT / "README.md").read_text().split(FINDINGS_BEGIN)[1].split(FINDINGS_END)[0]
    assert len(table) + 2 == block.count("\n| ") <= 40  # header, rule and rows: on one screen


def test_one_line_keeps_whole_clauses_within_its_limit():
    text = "u_top 0.05: the skill is unsure; u_top 0.08: power 0.66 is under 0.8, so not judged at all here"
    assert one_line(text, 60) == "u_top 0.05: the skill is unsure ..."
    assert one_line("short", 60) == "short" and one_line(float("nan"), 60) == ""
