"""Build and load bedarmor's LAMMPS plugin (`pair_style bedarmor/granular`, docs/dem.md).

The plugin is compiled by the project's own install step (`python -m bedarmor.dem.plugin`, which
scripts/env.sh runs) with the system C++ compiler against the headers the `lammps` wheel ships
(`lammps/include/lammps`) and MPICH's in the environment; no LAMMPS source is used. The shared
object is named by a hash of the source, the compiler flags, the wheel's headers and library, and lives in the
environment (`<sys.prefix>/share/bedarmor/`), so a changed source or wheel builds a new one; a first
use without the install step builds it then.
"""

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

from bedarmor.dem.engine import lammps_path
from bedarmor.errors import InputError

SOURCE = Path(__file__).with_name("bedarmor_granular.cpp")
FLAGS = ["-O3", "-fno-math-errno", "-fPIC", "-shared", "-std=c++17", "-DLAMMPS_SMALLBIG"]


def _lammps_dir():
    from bedarmor.dem.engine import lammps_module

    return Path(lammps_module().__file__).parent


def _mpi_include():
    """The folder holding MPICH's mpi.h in this environment (pip puts it in <prefix>/include)."""
    folders = [Path(prefix) / "include" for prefix in dict.fromkeys([sys.prefix, sys.base_prefix])]
    for folder in [*folders, Path(sysconfig.get_paths()["include"]).parent]:
        if (folder / "mpi.h").exists():
            return folder
    raise InputError("MPICH's mpi.h is not in this environment; install it with: pip install 'lammps[mpi]'")


def plugin_path():
    """Where the built plugin is (or will be): named by the hash of what it is built from."""
    lammps = _lammps_dir()
    digest = hashlib.sha256()
    digest.update(SOURCE.read_bytes())
    digest.update(" ".join(FLAGS).encode())
    digest.update(str((lammps / "liblammps.so").stat().st_size).encode())
    for header in sorted((lammps / "include" / "lammps").glob("*.h")):
        digest.update(header.read_bytes())
    folder = Path(os.environ.get("BEDARMOR_PLUGIN_DIR", Path(sys.prefix) / "share" / "bedarmor"))
    return folder / f"bedarmor_granular-{digest.hexdigest()[:12]}plugin.so"


def build(force: bool = False) -> Path:
    """Compile the plugin (if it is not built yet) and return its path.

    Parameters
    ----------
    force : bool
        Build again even if the shared object exists.

    Returns
    -------
    Path
        The shared object, ready for LAMMPS's `plugin load`.
    """
    target = plugin_path()
    if target.exists() and not force:
        return target
    compiler = shutil.which(os.environ.get("CXX") or "g++") or shutil.which("c++")
    if compiler is None:
        raise InputError(
            "building bedarmor's LAMMPS plugin (contact_engine = 'lean') needs a C++ compiler: install g++ "
            "(Debian: apt-get install g++), or set contact_engine = 'granular' in [dem]."
        )
    lammps = _lammps_dir()
    mpi_lib = Path(sys.prefix) / "lib"
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(f".{os.getpid()}.tmp")
    command = [
        compiler,
        *FLAGS,
        f"-I{lammps / 'include' / 'lammps'}",
        f"-I{_mpi_include()}",
        str(SOURCE),
        "-o",
        str(partial),
        f"-L{lammps}",
        "-llammps",
        f"-Wl,-rpath,{lammps}",
        f"-L{mpi_lib}",
        f"-Wl,-rpath,{mpi_lib}",
    ]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        partial.unlink(missing_ok=True)
        first = next((line for line in done.stderr.splitlines() if "error" in line), done.stderr[-300:])
        raise InputError(f"bedarmor's LAMMPS plugin did not compile ({first.strip()})")
    partial.replace(target)
    return target


def load_commands() -> list[str]:
    """The LAMMPS command that loads the plugin (built first if needed)."""
    return [f"plugin load {lammps_path(build())}"]
