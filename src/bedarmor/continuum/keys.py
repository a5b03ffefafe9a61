"""The keys of a continuum-model config ([model], [solver], [scales]): light, for `--help`."""

from bedarmor.settings import Key

MODEL_KEYS = {
    "beta_hat": Key(
        "decay constant of the bed-load velocity profile in z_hat (Eq. 4), beta H, dimensionless; "
        "0 = uniform coefficients",
        low=0.0,
        required=True,
    ),
    "S_r": Key("segregation-velocity scale S_r = L q / (H <u_x>), dimensionless", low=0.0, required=True),
    "D_r": Key(
        "diffusive-remixing constant D_r = D L / (H^2 <u_x>), dimensionless (give D_r or ratio)",
        low=0.0,
        low_open=True,
    ),
    "ratio": Key(
        "bed-load ratio S_rn / D_rn = S_r beta_hat / D_r (the paper's 318), dimensionless (give D_r or "
        "ratio)",
        low=0.0,
        low_open=True,
    ),
    "z_c_hat": Key(
        "top of the creep zone, z_c / H, dimensionless; 0 = no creep zone", low=0.0, high=1.0, default=0.0
    ),
    "D_creep": Key(
        "creep-zone diffusivity D_rn below z_c, dimensionless: a number, or a CSV file with header "
        "z_hat,D_rn (joined in log D, held beyond its ends); default makes D_rn continuous at z_c",
        kind=object,
    ),
    "phi0": Key(
        "initial large-grain concentration: a number in [0, 1], or a CSV file with header z_hat,phi",
        kind=object,
        required=True,
    ),
}
SOLVER_KEYS = {
    "n_cells": Key("number of uniform finite-volume cells", kind=int, low=4, high=1_000_000, default=200),
    "t_end": Key("end time in t_hat = t <u_x> / L", low=0.0, low_open=True, required=True),
    "n_out": Key(
        "number of output times from 0 to t_end inclusive", kind=int, low=2, high=1_000_000, default=201
    ),
    "spacing": Key(
        "output-time spacing: 'linear', or 'log' (0, then logarithmic from t_first)",
        kind=str,
        default="linear",
        choices=("linear", "log"),
    ),
    "t_first": Key("first non-zero output time for log spacing, in t_hat", low=0.0, low_open=True),
    "rtol": Key("relative tolerance of the time integrator", low=1e-14, high=1e-2, default=1e-8),
    "atol": Key("absolute tolerance of the time integrator", low=1e-16, high=1e-2, default=1e-10),
}
SCALES_KEYS = {
    "H": Key("height of the granular pack [m]", low=0.0, low_open=True, required=True),
    "L": Key("length of the flume centreline [m]", low=0.0, low_open=True, required=True),
    "u_mean": Key(
        "depth-averaged streamwise grain velocity <u_x> [m/s]; time scale T = L / <u_x>",
        low=0.0,
        low_open=True,
        required=True,
    ),
}
SECTIONS = {"model": MODEL_KEYS, "solver": SOLVER_KEYS, "scales": SCALES_KEYS}
ALIASES = {"beta": "beta_hat", "z_c": "z_c_hat"}  # the [model] names of bedarmor 0.1, still accepted
