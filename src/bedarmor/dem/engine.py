"""Load the LAMMPS Python module from the `lammps[mpi]` wheel without the user setting LD_LIBRARY_PATH.

The wheel's liblammps links MPICH's libmpi.so.12, which pip puts in the environment's lib/; the
loader does not look there, so it is loaded first, globally (RTLD_GLOBAL), then lammps imported.
"""

import contextlib
import ctypes
import re
import sys
from pathlib import Path

from bedarmor.errors import InputError, brief

INSTALL_HINT = "LAMMPS is not installed; install it with: pip install 'lammps[mpi]'"


def _preload_mpi():
    """Load libmpi.so.12 from this environment's lib/ (if it is there) with global symbols."""
    for prefix in dict.fromkeys(
        [sys.prefix, sys.base_prefix, str(Path(sys.executable).resolve().parents[1])]
    ):
        library = Path(prefix) / "lib" / "libmpi.so.12"
        if library.exists():
            ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
            return library
    return None


def lammps_module():
    """The `lammps` module, ready to create instances (raises InputError with the install hint if missing)."""
    _preload_mpi()
    try:
        import lammps
    except ImportError:
        raise InputError(INSTALL_HINT) from None
    return lammps


def new_lammps(log_file=None):
    """A LAMMPS instance on MPI_COMM_WORLD (one rank, or all ranks under mpirun), screen output off."""
    lammps = lammps_module()
    try:
        instance = lammps.lammps(
            cmdargs=["-log", str(log_file) if log_file else "none", "-screen", "none", "-nocite"]
        )
    except OSError as err:
        raise InputError(
            f"LAMMPS could not be loaded ({brief(err)}); reinstall it with: pip install 'lammps[mpi]'"
        ) from None
    if not instance.has_package("GRANULAR"):
        raise InputError(
            "this LAMMPS build lacks the GRANULAR package; install the wheel: pip install 'lammps[mpi]'"
        )
    return instance


# Characters a path may hold bare in a LAMMPS command; any other printable one is protected by
# double quotes (LAMMPS then neither substitutes $ nor starts a comment at #).
_BARE = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./+=,:@~")
# Refused whatever the quoting: a double quote would end the quoted word; * and % are LAMMPS's own
# file-name wildcards (a time step, a rank) in restart and dump names.
_REFUSED = frozenset('"*%')


def lammps_path(path, wildcard=False) -> str:
    """A file or folder name as one word of a LAMMPS command, read back as exactly that name.

    A name of plain characters is given bare (so a deck's text does not change); one with spaces,
    $, #, quotes of the other kind or other printable characters is given in double quotes. A name
    with a control character (newline, tab, ...), a non-ASCII character (LAMMPS mangles them), a
    double quote, * or % is refused in one sentence: nothing in a path reaches LAMMPS as a command.
    wildcard=True lets a * through, for a dump's per-step file names.
    """
    text = str(path)
    refused = _REFUSED - {"*"} if wildcard else _REFUSED
    bad = sorted({c for c in text if c in refused or not (c.isascii() and c.isprintable())})
    if bad or not text:
        shown = ", ".join(repr(c) for c in bad) or "nothing"
        raise InputError(
            f"the path {text!r} cannot be given to LAMMPS (it holds {shown}); choose a folder name "
            "of printable ASCII without double quotes, * or %."
        )
    return text if set(text) <= _BARE | ({"*"} if wildcard else set()) else f'"{text}"'


# What a LAMMPS error during a run most often means for a bedarmor deck (the first words of its message).
BLEW_UP = "grains left the cell: the contacts blew up (friction, density, stiffness or the time step)"
LAMMPS_CAUSES = {
    "Neighbor list overflow": "a grain met more neighbours than LAMMPS allows: the skin is too large",
    "Lost atoms": BLEW_UP,
    "Out of range atoms": BLEW_UP,
    "Invalid restart file": "the restart file is damaged (cut short or edited)",
    "Cannot open restart file": "the restart file cannot be read",
}


def lammps_message(err) -> str | None:
    """LAMMPS's own error message (without its 'ERROR on proc N:' and its link), or None when `err`
    is not a LAMMPS error."""
    lines = str(err).strip().splitlines()
    if not lines or not lines[0].startswith("ERROR"):
        return None
    text = lines[0].split(":", 1)[1].strip() if ":" in lines[0] else lines[0]
    return re.sub(r"\s*\(src/[^)]*\)\s*$", "", text)  # LAMMPS's source file and line


@contextlib.contextmanager
def lammps_errors(lmp, out, latest_restart):
    """LAMMPS's errors inside the block as one sentence (InputError): what LAMMPS said, what it most
    often means, and the step from which the run's folder `out` can resume (`latest_restart()`: the
    newest complete restart, (step, path) or None). Other errors pass through."""
    try:
        yield
    except Exception as err:
        message = lammps_message(err)
        if message is None:
            raise
        cause = next((why for words, why in LAMMPS_CAUSES.items() if message.startswith(words)), None)
        try:
            kept = latest_restart()
        except InputError:
            kept = None
        where = (
            f"its frames to step {kept[0]} are kept and --resume continues from there"
            if kept
            else "nothing resumable was written; run it again after the change"
        )
        raise InputError(
            f"LAMMPS stopped the run in {str(out)!r}: {message.rstrip('.')}"
            + (f" ({cause})" if cause else "")
            + f"; {where}."
        ) from None
