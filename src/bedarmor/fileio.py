"""Files written whole or not at all: a kill during a write never leaves a torn state file."""

import contextlib
import errno
import json
import os
from pathlib import Path

from bedarmor.errors import InputError, brief


def writable(path):
    """path as a Path whose folder exists; else one sentence (an output never creates folders)."""
    path = Path(path)
    if not path.parent.is_dir():
        what = "is not a folder" if path.parent.exists() else "does not exist"
        raise InputError(f"cannot write {str(path)!r}: its folder {str(path.parent)!r} {what}.")
    return path


def write_text_atomic(path, text):
    """Write text to path through a temporary file in the same folder and a rename (atomic on POSIX);
    return the path."""
    path = writable(path)
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(text)
    os.replace(partial, path)
    return path


def launcher_rank():
    """This process's MPI rank from the launcher's environment (0 when not under mpirun)."""
    for name in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK"):
        if name in os.environ:
            return int(os.environ[name])
    return 0


def launcher_size():
    """The number of MPI ranks from the launcher's environment (1 when not under mpirun)."""
    for name in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE"):
        if name in os.environ:
            return int(os.environ[name])
    return 1


LOCK_NAME = ".bedarmor.lock"  # the file one_writer locks in a folder


@contextlib.contextmanager
def one_writer(folder):
    """Hold the folder's lock while a command writes into it: a second bedarmor process that asks
    for it is refused in one sentence. The lock is the kernel's (flock on folder/.bedarmor.lock), so
    a crash or a kill releases it: it is never left stuck. Under mpirun only rank 0 takes it."""
    import fcntl

    if launcher_rank() != 0:
        yield
        return
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    handle = open(folder / LOCK_NAME, "a")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        raise InputError(
            f"{str(folder)!r} is being written by another bedarmor process; wait for it to end or choose "
            "another folder."
        ) from None
    try:
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)
        handle.close()


def write_csv_atomic(table, path, **options):
    """A DataFrame written as CSV whole or not at all (a kill never leaves a torn or empty table)."""
    path = writable(path)
    partial = path.with_name(f".{path.name}.partial")
    table.to_csv(partial, **options)
    os.replace(partial, path)
    return path


BINARY_MAGIC = (b"PAR1", b"CDF\x01", b"CDF\x02", b"CDF\x05", b"\x89HDF\r\n\x1a\n")  # Parquet, NetCDF 3, HDF5


def is_text_table(path):
    """Whether a file is a text table (CSV) rather than Parquet or NetCDF, by its first bytes, whatever
    its name ends with (.csv, .txt, .tsv, .dat, none); a file that cannot be opened is judged by its
    suffix, so that the reader of its kind names the error."""
    try:
        with open(path, "rb") as handle:
            start = handle.read(8)
    except OSError:
        return Path(path).suffix.lower() in (".csv", ".txt", ".tsv", ".dat")
    return bool(start) and not start.startswith(BINARY_MAGIC)


OTHER_DELIMITERS = (";", "\t")  # what spreadsheets in many locales write instead of commas


def read_csv_table(path, what):
    """A user's CSV table as a DataFrame: comma-separated, or semicolon- or tab-separated where its
    header line holds no comma; blanks after a delimiter and around column names are ignored.
    InputError in one sentence (naming `what`) when it cannot be read."""
    import pandas as pd

    try:
        with open(path, encoding="utf-8") as handle:
            header = next((line for line in handle if line.strip()), "")
        separator = next((d for d in (",", *OTHER_DELIMITERS) if d in header), ",")
        table = pd.read_csv(path, sep=separator, skipinitialspace=True)
    except (OSError, ValueError) as err:  # pandas' parser errors and UnicodeDecodeError are ValueErrors
        raise InputError(f"{what} could not be read ({brief(err)}).") from None
    table.columns = [str(name).strip() for name in table.columns]
    return table


def read_json(path, kind=dict, what="a bedarmor record"):
    """The JSON value in path, which must be a `kind` (dict or list); InputError in one sentence
    when it is missing, torn, or of another shape."""
    path = Path(path)
    try:
        value = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise InputError(f"{str(path)!r} is not {what} ({brief(err)}).") from None
    if not isinstance(value, kind):
        raise InputError(f"{str(path)!r} is not {what} (it holds a {type(value).__name__}).")
    return value


def write_netcdf(layout, path):
    """Write a dataset held as plain arrays ({"data_vars", "coords", "attrs"}, as xarray.Dataset takes
    them; `measure.field.field_layout`) to NetCDF-4 with netCDF4, laid out as xarray's to_netcdf lays
    out such a dataset: contiguous variables, _FillValue NaN on floating ones, and each variable's
    non-index coordinates named in its `coordinates` attribute, so that it reads back identical.
    Written beside the target and renamed into place; returns the path. For the commands that must
    answer at once (xarray, pandas and, where installed, dask took 1.6 s of `model run`'s 3.0 s)."""
    import netCDF4
    import numpy as np

    coords, data = layout["coords"], layout["data_vars"]
    dims = {name: (d,) if isinstance(d, str) else tuple(d) for name, (d, _, _) in {**coords, **data}.items()}
    auxiliary = [name for name in coords if dims[name] != (name,)]
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
    writable(path)  # HDF5 would only say "permission denied"
    partial = path.with_name(f".{path.name}.partial")
    try:
        with netCDF4.Dataset(partial, "w", format="NETCDF4") as out:
            for name, (_, values, _) in {**coords, **data}.items():
                for dim, size in zip(dims[name], np.shape(values)):
                    if dim not in out.dimensions:
                        out.createDimension(dim, size)
            for name, (_, values, attrs) in {**data, **coords}.items():
                values = np.asarray(values)
                fill = np.nan if values.dtype.kind == "f" else None
                variable = out.createVariable(
                    name, values.dtype, dims[name], fill_value=fill, contiguous=True
                )
                named = [c for c in auxiliary if name in data and set(dims[c]) <= set(dims[name])]
                variable.setncatts({**attrs, **({"coordinates": " ".join(named)} if named else {})})
                variable[:] = values
            out.setncatts(layout["attrs"])
        os.replace(partial, path)
    except BaseException as err:
        _remove(partial)
        if isinstance(err, OSError):  # named by the file asked for, not by its partial
            raise OSError(err.errno, err.strerror or str(err), str(path)) from None
        raise
    return path


def _remove(path):
    """Remove a partial file if it exists (and its folder does)."""
    with contextlib.suppress(OSError):
        path.unlink()
