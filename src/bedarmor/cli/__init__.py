"""The `bedarmor` command: model, analyze, reproduce, scale.

Any wrong input is reported as one sentence on stderr with exit status 2, never a traceback.
"""

import os
import sys

from bedarmor.cli.parser import build_parser
from bedarmor.errors import InputError, brief

__all__ = ["build_parser", "main", "run"]


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except InputError as err:
        print(f"bedarmor: error: {err}", file=sys.stderr)
        return 2
    except (
        OSError
    ) as err:  # a path the system refuses: a folder for a file, a file for a folder, no permission
        where = f" {str(err.filename)!r}" if err.filename else ""
        print(f"bedarmor: error: cannot use{where}: {err.strerror or brief(err)}.", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "bedarmor: interrupted; what was finished is kept: run the same command again (with --resume for "
            "`dem run`) to continue.",
            file=sys.stderr,
        )
        return 130
    return 0


ENGINES_WITH_EXIT_WORK = ("lammps", "mpi4py")  # MPI_Finalize runs at exit: such commands exit normally


def run():
    """The `bedarmor` command: `main`, then an exit that skips the interpreter's teardown (0.2-0.7 s of
    freeing modules here) once everything is flushed; every file a command writes is closed when it
    returns (a dask.distributed client too). A command that loaded LAMMPS or MPI exits normally
    (MPI is finalized at exit)."""
    code = main()
    if any(name in sys.modules for name in ENGINES_WITH_EXIT_WORK):
        sys.exit(code)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
