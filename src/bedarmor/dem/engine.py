"""Load the LAMMPS Python module from the `lammps[mpi]` wheel without the user setting LD_LIBRARY_PATH.

The wheel's liblammps links MPICH's libmpi.so.12, which pip puts in the environment's lib/; the
loader does not look there, so it is loaded first, globally (RTLD_GLOBAL), then lammps imported.
"""

import ctypes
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
