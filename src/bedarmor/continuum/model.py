"""One continuum run: a RunConfig in, a ConcentrationField (xarray Dataset) out."""

from typing import TYPE_CHECKING

import numpy as np

from bedarmor._version import __version__
from bedarmor.continuum.profiles import diffusivity_profile, segregation_profile
from bedarmor.continuum.settings import DepthProfile, RunConfig
from bedarmor.continuum.solver import cell_centres, cell_faces, solve
from bedarmor.measure.field import check_field, field_layout

if TYPE_CHECKING:
    import xarray as xr


def initial_cells(phi0, n_cells):
    """Cell averages of the initial profile: a number, or a DepthProfile averaged over each cell.

    The samples are joined linearly (held constant beyond the first and last sample) and the
    interpolant is integrated exactly over each cell.
    """
    if not isinstance(phi0, DepthProfile):
        return np.full(n_cells, float(phi0))
    z_hat, phi = np.asarray(phi0.z_hat), np.asarray(phi0.value)
    nodes = np.concatenate([[0.0], z_hat, [1.0]])
    values = np.concatenate([[phi[0]], phi, [phi[-1]]])
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (values[1:] + values[:-1]) * np.diff(nodes))])
    faces = cell_faces(n_cells)
    position = np.clip(np.searchsorted(nodes, faces, side="right") - 1, 0, len(nodes) - 2)
    step = faces - nodes[position]
    slope = np.diff(values)[position] / np.where(np.diff(nodes)[position] > 0, np.diff(nodes)[position], 1.0)
    integral = cumulative[position] + values[position] * step + 0.5 * slope * step**2
    return np.diff(integral) * n_cells


def run(config: RunConfig, t_hat=None) -> "xr.Dataset":
    """Solve the segregation equation (Eq. 1) for one config.

    Parameters
    ----------
    config : RunConfig
        Model, solver and (optional) scales (`load_config`).
    t_hat : array_like, optional
        Output times (dimensionless, starting at 0) instead of the config's own.

    Returns
    -------
    xarray.Dataset
        A ConcentrationField phi_l(t, z), in s and m when the config has [scales] (t_hat, z_hat
        coordinates too), with S_rn and D_rn on the cell faces.
    """
    import xarray as xr

    return check_field(xr.Dataset(**run_layout(config, t_hat)))


def write_run(config: RunConfig, path) -> dict:
    """Solve one config and write its ConcentrationField to NetCDF without importing xarray (what
    `bedarmor model run` does: importing xarray, pandas and, where installed, dask took 1.6 s of its
    3.0 s against 0.24 s of solving). The file reads back identical to `run(config).to_netcdf`.

    Parameters
    ----------
    config : RunConfig
        Model, solver and (optional) scales.
    path : path
        The NetCDF file.

    Returns
    -------
    dict
        The field's sizes: {"t": times, "z": cells}.
    """
    from bedarmor.fileio import write_netcdf

    layout = run_layout(config)
    write_netcdf(layout, path)
    n_t, n_z = layout["data_vars"]["phi_l"][1].shape
    return {"t": n_t, "z": n_z}


def run_layout(config, t_hat=None):
    """The solved field of one config as plain arrays (`measure.field.field_layout`)."""
    m, s = config.model, config.solver
    faces = cell_faces(s.n_cells)
    S_faces = segregation_profile(faces, m.beta_hat, m.S_r, m.z_c_hat)
    creep = m.D_creep.at(faces, log=True) if isinstance(m.D_creep, DepthProfile) else m.D_creep
    D_faces = diffusivity_profile(faces, m.beta_hat, m.D_r, m.z_c_hat, creep)
    phi0 = initial_cells(m.phi0, s.n_cells)
    t_hat = s.output_times() if t_hat is None else np.asarray(t_hat, dtype=float)
    phi = solve(phi0, S_faces, D_faces, t_hat, rtol=s.rtol, atol=s.atol)
    return solution_layout(phi, t_hat, config, S_faces, D_faces)


def solution_layout(phi, t_hat, config, S_faces, D_faces):
    """A solution in the ConcentrationField layout (`measure.field`), with S_rn and D_rn on faces and
    the dimensionless t_hat, z_hat coordinates."""
    n_cells = phi.shape[1]
    z_hat = cell_centres(n_cells)
    scales = config.scales
    t = t_hat * scales.T if scales else t_hat
    z = z_hat * scales.H if scales else z_hat
    z_face = cell_faces(n_cells) * (scales.H if scales else 1.0)
    units = "m" if scales else "1"
    attrs = {
        "source": "continuum model",
        "bedarmor_version": __version__,
        "scheme": "finite volume, MUSCL/van Leer + Godunov flux, central diffusion, LSODA banded",
        "run_name": config.name,
        "z_s": float(z_face[-1]),
        **{
            f"{section}.{key}": value
            for section, table in config.to_dict().items()
            for key, value in table.items()
        },
    }
    layout = field_layout(phi, t, z, t_units="s" if scales else "1", z_units=units, attrs=attrs)
    layout["data_vars"]["S_rn"] = (
        "z_face",
        np.asarray(S_faces, float),
        {"long_name": "dimensionless segregation velocity on faces", "units": "1"},
    )
    layout["data_vars"]["D_rn"] = (
        "z_face",
        np.asarray(D_faces, float),
        {"long_name": "dimensionless diffusivity on faces", "units": "1"},
    )
    layout["coords"]["t_hat"] = ("t", np.asarray(t_hat, float), {"units": "1", "long_name": "t <u_x> / L"})
    layout["coords"]["z_hat"] = ("z", z_hat, {"units": "1", "long_name": "z / H"})
    layout["coords"]["z_face"] = ("z_face", z_face, {"units": units})
    return layout
