"""Synthetic inputs with known truth, for tests, benchmarks and users' own checks (cf. trackpy.artificial)."""

import numpy as np
import pandas as pd

from bedarmor.measure.particles import SPECIES
from bedarmor.physics import D_LARGE, D_SMALL


def random_walk_tracks(n_tracks, n_frames, dt, D, u_z=0.0, u_x=0.0, z0=0.01, species="large", seed=0):
    """Tracks drifting at (u_x, u_z) [m/s] with vertical diffusivity D [m^2/s], sampled every dt [s].

    Each track starts at z0 [m] (scalar or one per track); a ParticleTable with particle ids.
    """
    rng = np.random.default_rng(seed)
    steps = rng.normal(u_z * dt, np.sqrt(2 * D * dt), (n_tracks, n_frames))
    steps[:, 0] = 0.0
    z = np.cumsum(steps, axis=1) + np.broadcast_to(np.asarray(z0, float), (n_tracks,))[:, None]
    frame = np.tile(np.arange(n_frames), n_tracks)
    diameter = D_LARGE if species == "large" else D_SMALL
    return pd.DataFrame(
        {
            "frame": frame,
            "t": frame * dt,
            "x": (u_x * frame * dt).astype(float),
            "z": z.ravel(),
            "d": diameter,
            "species": pd.Categorical(np.full(frame.size, species), dtype=SPECIES),
            "particle": np.repeat(np.arange(n_tracks), n_frames),
        }
    )
