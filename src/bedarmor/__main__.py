"""`python -m bedarmor`: the `bedarmor` command, for environments whose scripts are not on PATH."""

from bedarmor.cli import run

if __name__ == "__main__":
    run()
