"""Synthetic laser-sheet images of 3-D particles, with their ground truth (independent of the detector).

The sheet |y - y0| <= thickness/2 cuts each sphere in a disk of radius sqrt(R^2 - dy^2) (dy its
centre's distance to the sheet, 0 inside). The dyed fluid glows; grains are dark. A frame is
    I = I0 * background(x, z) * stripes(x, z) * (1 - contrast * coverage + halo * ring),
blurred by a Gaussian point-spread function, with shot (Poisson) and read (Gaussian) noise, where
coverage is the exact-edge anti-aliased union of the disks, ring a bright rim outside each disk
that decays as exp(-distance / halo_width) (the refraction halo of partial index matching),
background a smooth gradient and stripes a sinusoidal modulation (the index-mismatch stripes of
the paper's Fig. S2), whose amplitude may grow with depth (stripes at the top row, stripes_deep at
the bottom). contrast < 1 leaves the grain interior partly bright. With partial_cuts and a sheet of
thickness 2w, a grain darkens a pixel by the share of the sheet's thickness it fills there: the
chord of the sphere along y at that pixel, clipped to the sheet, over 2w, so that grains cut near
their poles show as small faint disks.
"""

from dataclasses import dataclass

import numba
import numpy as np
import pandas as pd
from scipy import ndimage

from bedarmor.errors import InputError
from bedarmor.measure.concentration import laser_sheet


@dataclass(frozen=True)
class Look:
    """Optics and noise of a camera: gradient (relative amplitude of the smooth background), stripes
    (relative amplitude) with wavelength [px] and angle [deg], blur (sigma of the Gaussian
    point-spread function) [px], photons at full brightness (Poisson noise; 0 = none), contrast of
    a grain against the fluid (1 = black grains; partial index matching leaves them brighter),
    halo (brightness of the rim outside each grain, relative to the fluid) with halo_width [px],
    read_noise (Gaussian, relative to full brightness); stripes_deep: the stripes' amplitude at the
    bottom row (None: `stripes` everywhere; linear in depth between); partial_cuts: grains darken by
    the share of the sheet's thickness they fill (module docstring; needs a sheet thickness)."""

    gradient: float = 0.0
    stripes: float = 0.0
    stripe_wavelength: float = 60.0
    stripe_angle: float = 80.0
    blur: float = 0.8
    photons: float = 0.0
    contrast: float = 0.8
    halo: float = 0.0
    halo_width: float = 2.0
    read_noise: float = 0.0
    stripes_deep: float | None = None
    partial_cuts: bool = False

    @classmethod
    def clean(cls):
        return cls()

    @classmethod
    def realistic(cls):
        """Background variation, stripes and shot noise at levels like the paper's raw image (Fig. S2A)."""
        return cls(gradient=0.3, stripes=0.15, blur=1.0, photons=400.0)

    @classmethod
    def hard(cls):
        """Wide blur, a halo, grains far from black, read noise: the worst optics the pipeline is held to."""
        return cls(
            gradient=0.3, stripes=0.15, blur=1.6, photons=400.0, contrast=0.45, halo=0.25, read_noise=0.01
        )

    @classmethod
    def noisy(cls):
        """The hard look at the issue-24 camera's noise: about one photon per count of an 8-bit frame
        (255 photons at full brightness) and read noise of 4 counts."""
        return cls(
            gradient=0.3, stripes=0.15, blur=1.6, photons=255.0, contrast=0.45, halo=0.25, read_noise=4 / 255
        )

    @classmethod
    def index_matched(cls):
        """The optics of a real index-matched bed (issue 34 part 7), all together: grains only partly dark
        (half the fluid's brightness), near-vertical stripes whose amplitude grows with depth to about
        the contrast itself, a long-wavelength lighting gradient of +-35 %, a 1.6 px blur, under one
        photon per count (the fluid at 140 of 255 counts, 100 photons) with read noise of 3 counts, and
        partial cuts (render with a sheet of d_s / 10, the paper's "thickness ~ d/10")."""
        return cls(
            gradient=0.7,
            stripes=0.05,
            stripes_deep=0.5,
            stripe_wavelength=40.0,
            stripe_angle=3.0,
            blur=1.6,
            photons=100.0,
            contrast=0.5,
            read_noise=3 / 140,
            partial_cuts=True,
        )


SHEET_INDEX_MATCHED = 1.5e-4  # m: the paper's laser sheet, "thickness ~ d/10" (Methods), for d_s


def look_grid():
    """The looks the detector is held to, by name: the clean, realistic and hard presets, and PSF sigma
    0.5-2 px with and without a halo (0.3), for grains near black (contrast 0.8) and far from black
    (0.45); each with the realistic gradient, stripes, shot and read noise; and four of them at the
    noise of issue 24's camera (255 photons at full brightness, read noise 4 of 255 counts)."""
    looks = {"clean": Look.clean(), "realistic": Look.realistic(), "hard": Look.hard()}
    sweep = [("", blur, halo, 400.0, 0.01) for blur in (0.5, 1.0, 1.6, 2.0) for halo in (0.0, 0.3)]
    sweep += [("camera noise, ", blur, 0.3, 255.0, 4 / 255) for blur in (1.0, 1.6)]
    for contrast in (0.8, 0.45):
        for label, blur, halo, photons, read_noise in sweep:
            looks[f"{label}sigma {blur:g} px, halo {halo:g}, contrast {contrast:g}"] = Look(
                gradient=0.3,
                stripes=0.15,
                blur=blur,
                photons=photons,
                contrast=contrast,
                halo=halo,
                read_noise=read_noise,
            )
    return looks


@numba.njit(cache=True)
def _draw_disks(shape, columns, rows, radii, halo_width):
    """Coverage in [0, 1] of the union of disks, with a one-pixel linear edge ramp (exact at the edge),
    and the halo ring: exp(-distance outside the nearest edge / halo_width), 0 inside a disk."""
    coverage = np.zeros(shape, dtype=np.float32)
    ring = np.zeros(shape, dtype=np.float32)
    n_rows, n_cols = shape
    reach = 6.0 * halo_width if halo_width > 0 else 0.0
    for k in range(columns.size):
        c, r, radius = columns[k], rows[k], radii[k]
        for i in range(max(int(r - radius - reach - 1), 0), min(int(r + radius + reach + 2), n_rows)):
            for j in range(max(int(c - radius - reach - 1), 0), min(int(c + radius + reach + 2), n_cols)):
                outside = np.sqrt((i - r) ** 2 + (j - c) ** 2) - radius
                value = min(max(0.5 - outside, 0.0), 1.0)
                if value > coverage[i, j]:
                    coverage[i, j] = value
                if halo_width > 0 and outside > -0.5:
                    rim = np.exp(-max(outside, 0.0) / halo_width)  # blended by (1 - coverage) in the frame
                    if rim > ring[i, j]:
                        ring[i, j] = rim
    return coverage, ring


@numba.njit(cache=True)
def _sheet_share(shape, columns, rows, radii, sphere_radii, offsets, half_width):
    """Per pixel, the largest share of the sheet's thickness (2 half_width [px]) that one sphere fills
    along y: its chord there, centred at its offset from the sheet's mid-plane [px], clipped to the
    sheet; with a one-pixel edge ramp at the cut disk's radius (radii), as `_draw_disks`."""
    share = np.zeros(shape, dtype=np.float32)
    n_rows, n_cols = shape
    for k in range(columns.size):
        c, r, radius, sphere, offset = columns[k], rows[k], radii[k], sphere_radii[k], offsets[k]
        for i in range(max(int(r - radius - 1), 0), min(int(r + radius + 2), n_rows)):
            for j in range(max(int(c - radius - 1), 0), min(int(c + radius + 2), n_cols)):
                rho = np.sqrt((i - r) ** 2 + (j - c) ** 2)
                ramp = min(max(0.5 - (rho - radius), 0.0), 1.0)
                chord = np.sqrt(max(sphere**2 - min(rho, radius) ** 2, 0.0))
                overlap = min(offset + chord, half_width) - max(offset - chord, -half_width)
                value = ramp * min(max(overlap / (2 * half_width), 0.0), 1.0)
                if value > share[i, j]:
                    share[i, j] = value
    return share


def illumination(shape, look, seed=0):
    """background x stripes on the frame grid (rows, columns): a smooth random gradient and a sinusoid."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float32)
    u, v = cols / shape[1] - 0.5, rows / shape[0] - 0.5
    a = rng.uniform(-1, 1, 5)
    smooth = a[0] * u + a[1] * v + a[2] * u * v + a[3] * u**2 + a[4] * v**2
    smooth = smooth / max(np.ptp(smooth), 1e-12)
    angle = np.deg2rad(look.stripe_angle)
    phase = rng.uniform(0, 2 * np.pi)
    stripes = np.sin(
        2 * np.pi * (cols * np.cos(angle) + rows * np.sin(angle)) / look.stripe_wavelength + phase
    )
    amplitude = look.stripes
    if look.stripes_deep is not None:  # linear in depth: the top row has `stripes`, the bottom `stripes_deep`
        amplitude = look.stripes + (look.stripes_deep - look.stripes) * rows / max(shape[0] - 1, 1)
    return (1 + look.gradient * smooth) * (1 + amplitude * stripes)


def render_frame(section, calibration, shape, look=Look(), seed=0, lighting_seed=None, thickness=0.0):
    """One image (float32, fluid near 1) of a 2-D section (x, z, d [m]) at a calibration and shape (rows,
    cols); `seed` draws the noise, `lighting_seed` (default `seed`) the gradient and stripes. With
    look.partial_cuts and a sheet `thickness` [m], the section's sphere_d and sheet_offset [m] (the
    sphere's diameter and its centre's y from the sheet's mid-plane) set how dark each pixel is."""
    columns, rows = calibration.to_pixels(section["x"].to_numpy(), section["z"].to_numpy())
    radii = 0.5 * section["d"].to_numpy() * calibration.px_per_m
    coverage, ring = _draw_disks(
        shape,
        columns.astype(np.float64),
        rows.astype(np.float64),
        radii.astype(np.float64),
        float(look.halo_width if look.halo else 0.0),
    )
    if look.partial_cuts and thickness > 0:
        coverage = _sheet_share(
            shape,
            columns.astype(np.float64),
            rows.astype(np.float64),
            radii.astype(np.float64),
            (0.5 * section["sphere_d"].to_numpy() * calibration.px_per_m).astype(np.float64),
            (section["sheet_offset"].to_numpy() * calibration.px_per_m).astype(np.float64),
            float(0.5 * thickness * calibration.px_per_m),
        )
    rim = look.halo * ring * (1 - coverage)
    lighting = illumination(shape, look, seed if lighting_seed is None else lighting_seed)
    image = lighting * (1 - look.contrast * coverage + rim)
    if look.blur > 0:
        image = ndimage.gaussian_filter(image, look.blur)
    rng = np.random.default_rng(seed + 1)
    if look.photons > 0:
        image = rng.poisson(np.clip(image, 0, None) * look.photons) / look.photons
    if look.read_noise > 0:
        image = image + rng.normal(0.0, look.read_noise, image.shape)
    return image.astype(np.float32)


def render(
    particles: pd.DataFrame,
    y0: float,
    calibration,
    shape: tuple[int, int],
    *,
    look: Look = Look(),
    thickness: float = 0.0,
    x_period: float | None = None,
    seed: int = 0,
) -> tuple[np.ndarray, pd.DataFrame]:
    """Laser-sheet frames and their ground truth of 3-D particles cut by the sheet at y0.

    Parameters
    ----------
    particles : DataFrame
        A 3-D ParticleTable (with y), e.g. a DEM run's frames.
    y0, thickness : float
        Sheet position and thickness [m].
    calibration : Calibration
        Image scale and the row of the channel bottom.
    shape : (rows, cols)
        Frame size [px].
    look : Look
        Optics and noise of the camera.
    x_period : float, optional
        A periodic DEM cell length [m], tiled in x to fill the frame (copy k of a grain gets
        particle id + (k + 1) x 10^digits, so every drawn disk has its own id).
    seed : int
        Seed of the lighting (fixed through the record, as the sheet and its stripes are fixed in the
        lab) and of the noise (new in every frame).

    Returns
    -------
    frames : numpy.ndarray
        (n, rows, cols) float32 images, fluid near 1.
    truth : DataFrame
        frame, t, x, z [m], d (apparent) [m], species, particle, column, row [px]. With
        look.partial_cuts and a thickness, d is the disk in which the grain is at least half as dark
        as a whole one (`half_dark_diameter`: the sphere's section at the sheet's mid-plane), and
        d_cut the largest cut inside the sheet; cuts that never reach half darkness are drawn but
        left out of the truth (they have no such disk, and the detector finds none of them).
        attrs["frame_times"]: {frame: t [s]} of every image, a frame with no grain in view included.
    """
    if look.partial_cuts:  # the sphere and its offset from the sheet, for the share of the sheet it fills
        particles = particles.assign(sphere_d=particles["d"], sheet_offset=particles["y"] - y0)
    section = laser_sheet(particles, y0, thickness)
    if x_period:
        x_max = calibration.x0 + shape[1] / calibration.px_per_m
        copies = int(np.ceil((x_max - section["x"].min()) / x_period)) + 1
        offset = 10 ** len(str(int(section["particle"].max()))) if "particle" in section else 0
        section = pd.concat(
            [
                section.assign(
                    x=section["x"] + k * x_period,
                    **({"particle": section["particle"] + (k + 1) * offset} if offset else {}),
                )
                for k in range(-1, copies)
            ],
            ignore_index=True,
        )
    columns, rows = calibration.to_pixels(section["x"].to_numpy(), section["z"].to_numpy())
    radius_px = 0.5 * section["d"].to_numpy() * calibration.px_per_m
    visible = (
        (columns + radius_px > 0)
        & (columns - radius_px < shape[1] - 1)
        & (rows + radius_px > 0)
        & (rows - radius_px < shape[0] - 1)
    )
    times = section.groupby("frame")["t"].first().sort_index()  # every cut frame, none in view too
    numbers = times.index.to_numpy()
    section = section[visible].assign(column=columns[visible], row=rows[visible])
    if section.empty:
        raise InputError(
            f"no grain the sheet cuts lies inside the {shape[0]} x {shape[1]} px frame at "
            f"{calibration.px_per_mm:g} px/mm; check --shape, --px-per-mm, --bottom-row and --x0."
        )
    parts = dict(tuple(section.groupby("frame", sort=False)))  # one pass, not a mask per frame
    frames = [
        render_frame(
            parts.get(number, section.iloc[:0]),
            calibration,
            shape,
            look,
            seed + 7919 * k,
            lighting_seed=seed,
            thickness=thickness,
        )
        for k, number in enumerate(numbers)
    ]
    truth = section.reset_index(drop=True)
    if look.partial_cuts and thickness > 0:
        half = half_dark_diameter(truth["sphere_d"].to_numpy(), truth["sheet_offset"].to_numpy(), thickness)
        truth = truth.assign(d_cut=truth["d"], d=half)
        truth = truth[truth["d"] > 0].reset_index(drop=True)  # fainter cuts: drawn, not in the truth
    truth.attrs["frame_times"] = {int(n): float(t) for n, t in times.items()}  # one per image
    return np.stack(frames), truth


def half_dark_diameter(sphere_d, offset, thickness):
    """Diameter [m] of the disk in which a sphere (diameter sphere_d, centre offset [m] from the sheet's
    mid-plane) fills at least half the sheet's thickness: where a partly cut grain is half as dark as
    a whole one, the level its edge is found at. Its chord there is max(|offset|, thickness / 4) from
    the centre, so the disk is the sphere's section at its mid-plane (the unbiased section of
    stereology) wherever |offset| > thickness / 4; 0 for a sphere that never fills half the sheet."""
    reach = np.maximum(np.abs(offset), 0.25 * thickness)
    radius = 0.5 * np.asarray(sphere_d, dtype=float)
    return 2.0 * np.sqrt(np.clip(radius**2 - reach**2, 0.0, None))
