"""Rewrite README.md's findings table from the committed claims (bedarmor.report.findings).

python scripts/findings.py          # rewrite README.md
python scripts/findings.py --check  # exit 1 if README.md's table is not the committed claims'
"""

import argparse
import sys
from pathlib import Path

from bedarmor.report.findings import with_findings

ROOT = Path(__file__).resolve().parents[1]


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--check", action="store_true", help="only check; exit 1 where it differs")
    args = parser.parse_args()
    readme = ROOT / "README.md"
    text = readme.read_text()
    new = with_findings(text, ROOT)
    if args.check:
        sys.exit(0 if new == text else 1)
    readme.write_text(new)
    print(f"rewrote the findings table of {readme}")


if __name__ == "__main__":
    main()
