"""`python -m bedarmor.cli`: the `bedarmor` command."""

from bedarmor.cli import run

run()
