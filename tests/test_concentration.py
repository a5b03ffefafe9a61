"""Concentration maps against closed-form disk and sphere geometry, stereology and known surfaces."""

import numpy as np
import pandas as pd
import pytest
from scipy import integrate

from bedarmor.measure.concentration import bin_time, concentration_field, laser_sheet
from bedarmor.measure.surface import surface_and_threshold, surface_elevation


def particles(x, z, d, species, frame=0, y=None):
    n = len(x)
    data = {
        "frame": np.full(n, frame),
        "t": np.full(n, float(frame)),
        "x": x,
        "z": z,
        "d": d,
        "species": species,
    }
    if y is not None:
        data["y"] = y
    return pd.DataFrame(data)


def chord_area(r, zc, low, high):
    """Area of a disk between two heights, by quadrature of its chord (independent of the code)."""
    a, b = max(low, zc - r), min(high, zc + r)
    return (
        integrate.quad(
            lambda s: 2 * np.sqrt(max(r * r - (s - zc) ** 2, 0.0)), a, b, epsabs=0, epsrel=1e-12, limit=200
        )[0]
        if b > a
        else 0.0
    )


def test_disk_areas_per_bin_equal_the_chord_integral():
    r, zc, dz, width = 1.5e-3, 2.37e-3, 4e-4, 0.01
    field = concentration_field(
        particles([0.005], [zc], [2 * r], ["large"]), dz, z_range=(0.0, 0.006), width=width
    )
    edges = np.arange(0, 0.006 + 1e-12, dz)
    truth = [chord_area(r, zc, lo, hi) / (width * dz) for lo, hi in zip(edges[:-1], edges[1:])]
    np.testing.assert_allclose(field["packing"].values[0], truth, atol=1e-12)
    assert field["packing"].values[0].sum() * width * dz == pytest.approx(np.pi * r * r, rel=1e-12)


def test_sphere_slab_volumes_equal_the_cap_formula():
    r, zc, dz = 1.5e-3, 3.1e-3, 1e-3
    table = particles([0.0], [zc], [2 * r], ["small"], y=[0.0])
    field = concentration_field(table, dz, z_range=(0.0, 0.006), width=1.0, depth=1.0, volumetric=True)
    cap = lambda h: np.pi * h * h * (3 * r - h) / 3  # volume of a cap of height h, 0 <= h <= 2r
    below = lambda z: cap(np.clip(z - (zc - r), 0, 2 * r))
    edges = np.arange(0, 0.006 + 1e-12, dz)
    np.testing.assert_allclose(field["packing"].values[0] * dz, np.diff(below(edges)), atol=1e-15)
    assert field["packing"].values[0].sum() * dz == pytest.approx(4 / 3 * np.pi * r**3, rel=1e-12)


def test_mixed_row_concentration_is_the_area_ratio():
    # one large and one small disk on the same centre line: phi_l at the centre row = chord ratio
    rl, rs = 1.5e-3, 0.75e-3
    table = particles([0.0, 0.01], [0.002, 0.002], [2 * rl, 2 * rs], ["large", "small"])
    field = concentration_field(table, 1e-4, z_range=(0.0, 0.004), width=0.02)
    phi = field["phi_l"].sel(z=0.00195, method="nearest").item()
    low, high = 0.0019, 0.002
    large, small = chord_area(rl, 0.002, low, high), chord_area(rs, 0.002, low, high)
    assert phi == pytest.approx(large / (large + small), rel=1e-9)
    # rows only the large disk reaches are pure large; rows with no disk are undefined
    assert field["phi_l"].sel(z=0.0006, method="nearest").item() == pytest.approx(1.0)
    assert np.isnan(field["phi_l"].sel(z=0.00395, method="nearest").item())


def test_laser_sheet_gives_the_cut_circle():
    table = particles(
        [0.0, 0.0, 0.0], [0.01, 0.02, 0.03], [3e-3, 3e-3, 3e-3], ["large"] * 3, y=[0.001, 0.0, 0.0016]
    )
    section = laser_sheet(table, 0.0)
    assert len(section) == 2  # the third sphere (dy = 1.6 mm > R) is not cut
    np.testing.assert_allclose(section["d"], [2 * np.sqrt(1.5e-3**2 - 1e-6), 3e-3])
    assert list(section["species"]) == ["large", "large"]


def test_laser_sheet_matches_volume_fractions_by_stereology():
    # Delesse: for randomly placed spheres the expected area fraction on a plane is the volume fraction.
    rng = np.random.default_rng(4)
    n = 40000
    d = np.where(rng.random(n) < 0.3, 3e-3, 1.5e-3)
    table = particles(
        rng.uniform(0, 0.1, n),
        rng.uniform(0, 0.02, n),
        d,
        np.where(d > 2e-3, "large", "small"),
        y=rng.uniform(-0.05, 0.05, n),
    )
    dz = 2e-3
    volume = concentration_field(table, dz, z_range=(0.004, 0.016), width=0.1, depth=0.1, volumetric=True)
    sheets = [
        concentration_field(table, dz, z_range=(0.004, 0.016), width=0.1, slice_y=y0)["phi_l"].values[0]
        for y0 in np.linspace(-0.04, 0.04, 17)
    ]
    np.testing.assert_allclose(np.mean(sheets, axis=0), volume["phi_l"].values[0], atol=0.02)


def test_square_lattice_packing_and_surface():
    # a square lattice of equal disks (spacing 2r) fills pi/4 of each layer; the surface is near its top
    r = 1e-3
    xs, zs = np.meshgrid(np.arange(50) * 2 * r + r, np.arange(8) * 2 * r + r)
    table = particles(xs.ravel(), zs.ravel(), np.full(xs.size, 2 * r), ["small"] * xs.size)
    field = concentration_field(table, 2 * r, z_range=(0.0, 0.02), width=0.1)
    np.testing.assert_allclose(field["packing"].values[0][:8], np.pi / 4, rtol=1e-12)
    # with dz = r/50 the layers' bulk packing is pi/4 (the mean over the lower six whole layers), and
    # the top layer crosses half of it, pi/8, at u from its centre where chord/(2r) = sqrt(1 - u^2/r^2) = pi/8
    fine = concentration_field(table, r / 50, z_range=(0.0, 0.02), width=0.1)
    assert fine.attrs["surface_packing"] == pytest.approx(np.pi / 8, rel=0.01)
    h = np.sqrt(1 - (np.pi / 8) ** 2) * r
    assert fine.attrs["z_s"] == pytest.approx(15 * r + h, abs=r / 50)


def test_the_surface_is_at_half_the_saturated_packing_whatever_it_is():
    """A smooth bed profile saturating at C_sat, then a linear fall to 0 over 4 mm: z_s sits where it
    crosses C_sat / 2, for a sheet-like 0.6 as for the paper's experiments' 0.7 (whose half is its 0.35)."""
    from bedarmor.measure.field import make_field

    z = np.arange(0.0, 0.04, 2.5e-4) + 1.25e-4
    for saturated in (0.6, 0.7):
        packing = np.clip(saturated * (0.034 - z) / 0.004, 0.0, saturated)
        field = make_field(np.full((1, z.size), 0.3), [0.0], z, packing=packing[None, :])
        z_s, threshold = surface_and_threshold(field)
        assert threshold == pytest.approx(saturated / 2, rel=1e-9)
        assert z_s == pytest.approx(0.032, abs=1e-6)


def test_surface_elevation_interpolates_the_crossing():
    z = np.array([0.0, 1.0, 2.0, 3.0])
    assert surface_elevation([0.6, 0.6, 0.3, 0.0], z)[0] == pytest.approx(1 + 0.25 / 0.3)
    assert np.isnan(surface_elevation([0.1, 0.1, 0.1, 0.1], z)[0])


def test_time_bins_average_frames():
    frames = [
        particles([0.0], [0.002], [2e-3], [s], frame=k)
        for k, s in enumerate(["large", "small", "large", "small"])
    ]
    field = concentration_field(pd.concat(frames), 1e-3, z_range=(0.0, 0.004), width=0.01)
    binned = bin_time(field, 2.0)
    assert binned.sizes["t"] == 2
    np.testing.assert_allclose(binned["phi_l"].values[:, 1], [0.5, 0.5])
