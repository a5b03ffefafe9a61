"""Background removal for laser-sheet frames: long-wavelength variation and index-mismatch stripes.

The fluid glows and the grains are dark, so the fluid's brightness B(x, z) is read where there is
fluid and carried across the grains. On 4 x 4 blocks, fluid blocks are told from grains by Otsu's
split of their brightness relative to a first estimate of B (less EROSION blocks beside every edge);
B is then a local plane through the fluid blocks under a Gaussian window (normalized differential
convolution, Knutsson & Westin 1993), a coarse mean inside large grains. The result is a "grain
map" g = (1 - I/B) / contrast: about 0 in the fluid and 1 inside grains, whatever the lighting did.
"""

import numba
import numpy as np
import pandas as pd
from scipy import fft, ndimage
from skimage.filters import threshold_otsu

LIGHTING_CHANGE = 0.02  # median relative change of B between frames that restarts its estimate
EROSION = 2  # blocks of fluid given up beside every grain edge
FINE_SCALE = 0.8  # blocks: sigma of the fine normalized convolution (follows stripes down to ~30 px)
STRIPE_COHERENCE = 0.5  # coherence of B's detail over the fluid above which its stripes orient the fill
STRIPE_REACH = 0.5  # grain diameters: sigma of the oriented window along the stripes
STRIPE_WIDTH = 0.8  # blocks: its sigma across them


def block_mean(image, factor):
    """Mean over factor x factor blocks (the image is cropped to a multiple of factor), float32."""
    rows, cols = (s // factor * factor for s in image.shape)
    return _block_mean(np.ascontiguousarray(image[:rows, :cols], dtype=np.float32), factor)


@numba.njit(cache=True)
def _block_mean(image, factor):
    """Block means of an image whose sides are multiples of factor (rows read in order)."""
    rows, cols = image.shape[0] // factor, image.shape[1] // factor
    out = np.zeros((rows, cols), dtype=np.float32)
    scale = np.float32(1.0 / (factor * factor))
    for i in range(rows):
        for a in range(factor):
            line = image[i * factor + a]
            for j in range(cols):
                total = np.float32(0.0)
                for b in range(factor):
                    total += line[j * factor + b]
                out[i, j] += total
    for i in range(rows):
        for j in range(cols):
            out[i, j] *= scale
    return out


def coarse_convolution(values, mask, sigma, factor=4):
    """normalized_convolution at a large sigma [blocks], computed on blocks `factor` times larger and
    interpolated back (the result is smooth at that scale anyway)."""
    rows, cols = values.shape
    coarse_values, coarse_mask = block_mean(values * mask, factor), block_mean(mask.astype(float), factor)
    total, weight = normalized_convolution(coarse_values, coarse_mask, sigma / factor, masked=False)
    return tuple(_expand(a, (rows, cols), factor) for a in (total, weight))


def _expand(array, shape, factor):
    """Each coarse cell repeated factor x factor times, cropped or edge-padded to shape."""
    out = np.repeat(np.repeat(array, factor, axis=0), factor, axis=1)
    pad = [(0, max(s - o, 0)) for s, o in zip(shape, out.shape)]
    return np.pad(out, pad, mode="edge")[: shape[0], : shape[1]]


def normalized_convolution(values, mask, sigma, masked=True):
    """(G_sigma*(values mask), G_sigma*(mask)): their ratio is a smooth fill of values from where mask is
    1 (masked=False: values already multiplied by the mask)."""
    weight = ndimage.gaussian_filter(mask.astype(float), sigma, truncate=3.0)
    total = ndimage.gaussian_filter(values * mask if masked else values, sigma, truncate=3.0)
    return total, weight


def fluid_brightness(image, grain_px, factor=4, previous=None):
    """B(x, z) on the full grid and on factor x factor blocks: the fluid's brightness, interpolated
    across grains.

    grain_px: the largest grain diameter in pixels (sets the envelope and the coarse scale). The fluid
    blocks are told from the grains twice: first against a smooth envelope of the brightest blocks,
    then against the first B, which follows the stripes, so that a stripe's trough is not taken for a
    grain when the grains are far from black (`plane_fill` each time); `detect.detect_in_record`
    then reads B again around its detections (`grain_map_around`). `previous`: the block B of an
    earlier frame of the same record: it is kept (times the frame's overall gain) unless the fluid
    blocks moved against it by more than LIGHTING_CHANGE (median relative change) beyond what the
    frame's own noise explains (`noise_allowance`), when the estimate starts afresh; the third
    value says whether it was kept.
    """
    small = block_mean(image, factor).astype(float)
    coarse = grain_px / factor
    brightness = None
    if previous is not None and previous.shape == small.shape and previous.max() > 0:
        ratio = small / np.maximum(previous, 1e-12)
        fluid = fluid_blocks(ratio)
        if fluid.any():
            gain = np.median(ratio[fluid])
            change = np.median(np.abs(smoothed_over(ratio, fluid)[fluid] / gain - 1))
            if change <= LIGHTING_CHANGE + noise_allowance(image, small, fluid, factor) / CHANGE_SMOOTHING:
                brightness = gain * previous  # the same lighting, its overall level followed
    carried = brightness is not None
    if brightness is None:
        first = fill_pass(small, fill_pass(small, envelope(small, coarse), coarse), coarse)
        stripes = stripe_direction(first, grain_px, factor, stripe_weight(small, first))
        brightness = first if stripes is None else fill_pass(small, first, coarse, stripes)
    return upsampled(brightness, image.shape, factor), brightness, carried


NOISE_MAD = 0.6745  # the median of |x| for x ~ N(0, 1)
CHANGE_SMOOTHING = 5  # blocks: a change of lighting is read on the ratio smoothed over 5 x 5 fluid blocks


def smoothed_over(values, mask, size=CHANGE_SMOOTHING):
    """values averaged over size x size blocks where mask holds (normalised convolution): a change of
    lighting is smooth, block noise is not (it falls by about `size`)."""
    total = ndimage.uniform_filter(np.where(mask, values, 0.0), size, mode="nearest")
    weight = ndimage.uniform_filter(mask.astype(float), size, mode="nearest")
    return np.where(weight > 0, total / np.maximum(weight, 1e-12), values)


def noise_allowance(image, small, fluid, factor):
    """What shot and read noise alone add to the median relative change of one fluid block between
    two frames: 0.6745 sqrt(2) x the median relative standard error of a fluid block's mean (from the
    scatter of its pixels; divided by CHANGE_SMOOTHING for the smoothed ratio). Without it, noisy
    records never keep their background and every frame is read twice (issue 24)."""
    squares = block_mean(np.square(image, dtype=np.float32), factor).astype(float)
    variance = np.maximum(squares - small**2, 0.0)
    relative = np.sqrt(variance[fluid] / factor**2) / np.maximum(small[fluid], 1e-12)
    return float(NOISE_MAD * np.sqrt(2.0) * np.median(relative))


def upsampled(blocks, shape, factor=4):
    """Block values back on the full grid (linear interpolation between block centres, clamped at the
    ends), float32."""
    rows = interpolation_weights(shape[0], blocks.shape[0], factor)
    cols = interpolation_weights(shape[1], blocks.shape[1], factor)
    return _interpolate(np.asarray(blocks, dtype=np.float64), *rows, *cols)


def interpolation_weights(n_full, n_blocks, factor):
    """(low block, high block, weight of the high one) for each of n_full pixels from n_blocks block
    centres."""
    position = np.clip((np.arange(n_full) + 0.5) / factor - 0.5, 0, n_blocks - 1)
    low = np.floor(position).astype(np.int64)
    return low, np.minimum(low + 1, n_blocks - 1), position - low


@numba.njit(cache=True)
def _interpolate(blocks, row_low, row_high, row_weight, col_low, col_high, col_weight):
    """Separable linear interpolation of blocks: along the columns first, then down the rows."""
    across = np.empty((blocks.shape[0], col_low.size))
    for r in range(blocks.shape[0]):
        for j in range(col_low.size):
            w = col_weight[j]
            across[r, j] = (1 - w) * blocks[r, col_low[j]] + w * blocks[r, col_high[j]]
    out = np.empty((row_low.size, col_low.size), dtype=np.float32)
    for i in range(row_low.size):
        w = row_weight[i]
        low, high = across[row_low[i]], across[row_high[i]]
        for j in range(col_low.size):
            out[i, j] = (1 - w) * low[j] + w * high[j]
    return out


FLUID_RIM_SIGMAS = 2.5  # the fluid is read beyond each detection's edge by this many PSF sigmas + 1 px
DARK = 0.8  # grain-map level (5-px mean) above which an undetected patch is kept out of the fluid


def grain_map_around(image, circles, sigma, grain, grain_px, background=None):
    """(grain map, block B, contrast) with B read around detected grains (circles: column, row, radius [px];
    sigma: the measured PSF [px]; grain: the first grain map): fluid beyond every grain's blurred rim
    and not where a 5-px mean of the grain map is over DARK (grains missed, disks cut by the border; found
    twice, the second time on the better map), and the grains' interiors (`masked_brightness`).
    background: the first block B; where it shows stripes, the fill follows them (`stripe_direction`)."""
    rim = FLUID_RIM_SIGMAS * max(sigma, 1.0) + 1
    detected = paint_labels(image.shape, circles, rim) > 0
    interior = paint_labels(image.shape, circles, -rim)
    stripes = None
    if background is not None:
        weight = stripe_weight(block_mean(image, 4).astype(float), background)
        stripes = stripe_direction(background, grain_px, weight=weight)
    for _ in range(2):
        dark = ndimage.binary_dilation(ndimage.uniform_filter(grain, 5) > DARK, iterations=int(np.ceil(rim)))
        full, blocks = masked_brightness(image, ~detected & ~dark, interior, grain_px, stripes=stripes)
        grain, contrast = darkness_and_contrast(image, full)
    if stripes is not None:  # the block B's residue across the stripes, read at 1 px and folded into it
        fluid = ~detected & (grain < RESIDUE_FLUID)
        solid = (interior > 0) & (ndimage.uniform_filter(grain, 5) > RESIDUE_SOLID)
        factor = stripe_residue(image / full, fluid, solid, contrast, stripes[0], grain_px)
        if np.sqrt(np.mean((factor - 1.0) ** 2)) > RESIDUE_SIGNIFICANT:
            blocks = blocks * block_mean(factor, 4)
            full = upsampled(blocks, image.shape)
            grain, contrast = darkness_and_contrast(image, full)
    return grain, blocks, contrast


RESIDUE_FLUID = 0.3  # grain map under which a pixel outside every detection reads the fluid's I / B
RESIDUE_SOLID = 0.7  # ... and over which (5-px mean) a detection's interior reads I / ((1 - c) B)
RESIDUE_MIN_WEIGHT = 1.0  # pixels' weight a 1-px bin across the stripes needs in a band to be read
RESIDUE_GAP = 8  # px: bins between read ones at most this far apart are interpolated, wider gaps left 1
RESIDUE_SIGNIFICANT = 0.02  # RMS of the residue's factor over which B takes it (the block fill's own
# error is ~1 % where stripes are weak: 0.8-1.4 % found on looks with 15 % stripes, 3.4-5 % on deep ones)


def stripe_residue(ratio, fluid, solid, contrast, direction, band_px):
    """The factor (full grid) that B is off by across the stripes: the ratio I / B over the fluid and
    I / ((1 - c) B) over whole grains' interiors (c: the contrast; weighted by (1 - c)^2, as an
    interior's error in darkness enters its ratio divided by 1 - c), averaged in 1-px bins across the
    stripes (direction: unit vector (rows, columns) along them) over bands of rows band_px apart
    (triangular weights reaching the next band's centre), smoothed over 1 px across, each band's
    profile divided by its mean (B's level stays the blocks'), and interpolated linearly between the
    bands' centres and the bins; 1 where a bin holds little weight. The stripes of index mismatch
    are straight and their profile changes slowly along them (their amplitude grows with depth), so
    a band holds many samples of each 1-px line where the blocks' fill holds a few."""
    rows, cols = ratio.shape
    row, col = np.mgrid[0:rows, 0:cols]
    u = col * direction[0] - row * direction[1]  # across the stripes [px]
    u = u - u.min()
    low = np.floor(u).astype(np.int64)
    bins = int(low.max()) + 2
    values = np.where(solid, ratio / max(1.0 - contrast, 1e-6), ratio)
    used = fluid.astype(float) + solid * (1.0 - contrast) ** 2
    centres = np.arange(0.5 * band_px, rows, band_px) if rows > band_px else np.array([0.5 * rows])
    profiles = np.ones((centres.size, bins))
    for k, centre in enumerate(centres):
        near = slice(max(int(centre - band_px), 0), min(int(np.ceil(centre + band_px)) + 1, rows))
        weight = used[near] * np.clip(1.0 - np.abs(row[near] - centre) / band_px, 0.0, None)
        where = low[near].ravel()
        total = ndimage.gaussian_filter1d(np.bincount(where, (weight * values[near]).ravel(), bins), 1.0)
        count = ndimage.gaussian_filter1d(np.bincount(where, weight.ravel(), bins), 1.0)
        good = count > RESIDUE_MIN_WEIGHT
        if good.any():  # the structure across the stripes only: the band's level stays the blocks'
            profile = total[good] / count[good]
            profiles[k] = bridged(good, profile / (np.sum(profile * count[good]) / np.sum(count[good])))
    position = np.clip((row - centres[0]) / band_px, 0, centres.size - 1)
    band_low = np.floor(position).astype(np.int64)
    band_high = np.minimum(band_low + 1, centres.size - 1)
    at = np.maximum(u - 0.5, 0.0)  # bin b holds u in [b, b + 1): its value is at u = b + 1/2
    low = np.floor(at).astype(np.int64)
    t, w = position - band_low, at - low
    high = np.minimum(low + 1, bins - 1)

    def across(band):
        return (1 - w) * profiles[band, low] + w * profiles[band, high]

    return ((1 - t) * across(band_low) + t * across(band_high)).astype(np.float32)


def bridged(good, values, gap=RESIDUE_GAP):
    """A band's profile on every bin from its values on the `good` bins (a boolean mask): linear
    between good bins at most `gap` bins apart, 1 (no correction) across wider gaps and beyond the
    ends. Leaving each unread bin at 1 halved the stripes' correction where grains leave the fluid
    sparse (the profile's regression on the true one was 0.46-0.67 in a deep-striped frame's lower
    half); interpolating across wider gaps, or taking their bins from the bands above and below,
    gave worse centres and diameters (docs/imaging.md, tenth step)."""
    axis = np.arange(good.size)
    read = np.flatnonzero(good)
    following = np.clip(np.searchsorted(read, axis), 0, read.size - 1)
    before, after = read[np.clip(following - 1, 0, read.size - 1)], read[following]
    inside = (axis >= read[0]) & (axis <= read[-1]) & (after - before <= gap)
    return np.where(good | inside, np.interp(axis, read, values), 1.0)


@numba.njit(cache=True)
def paint_labels(shape, circles, rim):
    """int32 image: k + 1 within radius + rim [px] of circle k (column, row, radius), 0 elsewhere."""
    out = np.zeros(shape, dtype=np.int32)
    rows, cols = shape
    for k in range(circles.shape[0]):
        cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2] + rim
        for i in range(max(int(cy - r), 0), min(int(cy + r) + 2, rows)):
            for j in range(max(int(cx - r), 0), min(int(cx + r) + 2, cols)):
                if r > 0 and (i - cy) ** 2 + (j - cx) ** 2 <= r * r:
                    out[i, j] = k + 1
    return out


def masked_brightness(image, fluid, interior, grain_px, factor=4, stripes=None):
    """B(x, z) (full grid, blocks) from the pixels the detections say are fluid (outside every grain
    and its blurred rim) and, where grains are not black, from their interiors: a grain of contrast c
    passes (1 - c) B, so I / (1 - c) there is B too (weighted by 1 - c, the share of its shot-noise
    precision). `interior` labels each grain's interior pixels by detection (0: none); c is the
    median darkness of the interiors against the fluid's own B, and an interior whose median
    darkness is more than 0.1 from c, or whose spread is over twice the typical one, is left out (a
    circle across two grains holds fluid). Each block's weighted mean then goes through
    `plane_fill`. Unlike the blocks' own brightness, the detections tell a grain from a stripe's
    trough, and the interiors carry the stripes across a dense bed."""
    weight = fluid.astype(np.float32)
    values = image * weight
    inside = interior > 0
    if inside.any():
        from_fluid, _ = _weighted_fill(values, weight, grain_px, factor, image.shape, stripes)
        darkness = 1.0 - image[inside] / from_fluid[inside]
        labels = interior[inside]
        stats = pd.Series(darkness).groupby(labels).quantile([0.25, 0.5, 0.75]).unstack()
        c = float(np.median(stats[0.5]))
        spread = stats[0.75] - stats[0.25]
        uniform = stats.index[(np.abs(stats[0.5] - c) < 0.1) & (spread < 2 * np.median(spread))]
        if 0.05 < c < 0.95 and len(uniform):
            kept = np.isin(interior, uniform.to_numpy())
            weight = weight + np.float32(1.0 - c) * kept
            values = values + kept * image  # (1 - c) x I / (1 - c)
    return _weighted_fill(values, weight, grain_px, factor, image.shape, stripes)


def _weighted_fill(values, weight, grain_px, factor, shape, stripes=None):
    """(full B, block B) from per-pixel weighted values: block means, then `plane_fill`."""
    block_weight = block_mean(weight, factor).astype(float)
    small = np.where(block_weight > 0, block_mean(values, factor) / np.maximum(block_weight, 1e-12), 0.0)
    brightness = plane_fill(
        small, block_weight, coarse_convolution(small, block_weight, grain_px / factor), stripes
    )
    return upsampled(brightness, shape, factor), brightness


def fill_pass(small, reference, coarse, stripes=None):
    """One estimate of B on the blocks: fluid blocks told against `reference`, then `plane_fill`."""
    fluid = fluid_blocks(small / np.maximum(reference, 1e-12))
    return plane_fill(small, fluid, coarse_convolution(small, fluid, coarse), stripes)


def envelope(small, coarse, factor=4):
    """A smooth envelope of the brightest blocks (a maximum filter over 1.2 grain diameters, then a
    Gaussian of one diameter), on blocks `factor` times larger and repeated back."""
    big = block_mean(small, factor)
    size = max(int(1.2 * coarse / factor), 3)
    smooth = ndimage.gaussian_filter(ndimage.maximum_filter(big, size=size), coarse / factor, truncate=3.0)
    return _expand(smooth, small.shape, factor)


def fluid_blocks(ratio):
    """Fluid blocks from their brightness relative to the fluid's estimate: above Otsu's split between
    the grains' level and the fluid's, less EROSION blocks at each edge (blocks that straddle an edge
    or lie in its blurred tail are not fluid)."""
    split = threshold_otsu(ratio) if np.ptp(ratio) > 0 else 0.6
    return ndimage.binary_erosion(ratio > split, iterations=EROSION)


def plane_fill(small, fluid, coarse_sums, stripes=None):
    """B on the block grid (fluid: a mask, or weights in [0, 1], the fluid share of each block): a
    local plane through the fluid blocks under a Gaussian window of FINE_SCALE
    blocks (normalized differential convolution, Knutsson & Westin 1993), so that a stripe's or a
    gradient's slope carries on across the strip beside a grain; the windowed mean where under 30 %
    of the window is fluid, and the coarse mean (coarse_sums) where the fine window holds none.
    stripes: (direction, reach [blocks]) from `stripe_direction`: the window is then FINE_SCALE wide
    across the stripes and `reach` long along them, so that B follows each stripe across a grain."""
    if stripes is None:
        sums, area = local_moments(small, fluid.astype(float), FINE_SCALE), 2 * np.pi * FINE_SCALE**2
    else:
        direction, reach = stripes
        sums = oriented_moments(small, fluid.astype(float), direction, reach, STRIPE_WIDTH)
        area = 2 * np.pi * STRIPE_WIDTH * reach
    mean = fill(sums["v"], sums["1"], *coarse_sums, small, fluid)
    enough = sums["1"] > 0.3 * area
    plane = np.where(enough, plane_value(sums), np.nan)
    return np.where(np.isfinite(plane), plane, mean)


def fill(fine_total, fine_weight, coarse_total, coarse_weight, small, fluid):
    """Windowed mean of the fluid blocks: the fine window's, the coarse one's where the fine window holds
    no fluid, the median fluid block where neither does."""
    blend = 1e-3  # the coarse estimate only matters where the fine one has no support
    mean = (fine_total + blend * coarse_total) / np.maximum(fine_weight + blend * coarse_weight, 1e-12)
    fluid = fluid > 0.5
    fallback = np.median(small[fluid]) if fluid.any() else small.max()
    return np.where(fine_weight + coarse_weight > 1e-9, mean, fallback)


def local_moments(values, weight, sigma):
    """Gaussian-windowed sums of weight x {1, dx, dy, dx^2, dx dy, dy^2} and of weight x values x {1, dx,
    dy} around every block (offsets in blocks), by separable correlation (float32)."""
    radius = int(np.ceil(3 * sigma))
    t = np.arange(-radius, radius + 1, dtype=np.float32)
    g = np.exp(-(t**2) / (2 * sigma**2))
    kernels = (g, t * g, t * t * g)

    def along(array, axis, order):
        return ndimage.correlate1d(array, kernels[order], axis=axis, mode="constant")

    w = weight.astype(np.float32)
    wv = (weight * values).astype(np.float32)
    w_rows = [along(w, 0, k) for k in range(3)]  # windowed along y with y^0, y^1, y^2
    wv_rows = [along(wv, 0, k) for k in range(2)]
    return {
        "1": along(w_rows[0], 1, 0),
        "x": along(w_rows[0], 1, 1),
        "xx": along(w_rows[0], 1, 2),
        "y": along(w_rows[1], 1, 0),
        "xy": along(w_rows[1], 1, 1),
        "yy": along(w_rows[2], 1, 0),
        "v": along(wv_rows[0], 1, 0),
        "vx": along(wv_rows[0], 1, 1),
        "vy": along(wv_rows[1], 1, 0),
    }


def oriented_moments(values, weight, direction, along, across):
    """local_moments under a Gaussian window `along` blocks long in `direction` (a unit vector: rows,
    columns) and `across` blocks wide, with offsets measured along it ("x") and across it ("y");
    by FFT (the window is long)."""
    half = int(np.ceil(3 * max(along, across)))
    di, dj = np.mgrid[-half : half + 1, -half : half + 1].astype(np.float64)
    u = di * direction[0] + dj * direction[1]
    v = -di * direction[1] + dj * direction[0]
    g = np.exp(-0.5 * (u / along) ** 2 - 0.5 * (v / across) ** 2)
    g[g < 1e-4] = 0.0

    w = correlator(weight.astype(np.float64), half)
    wv = correlator((weight * values).astype(np.float64), half)
    kernels = {"1": g, "x": u * g, "y": v * g, "xx": u * u * g, "xy": u * v * g, "yy": v * v * g}
    out = {name: w(kernel) for name, kernel in kernels.items()}
    out.update(v=wv(g), vx=wv(u * g), vy=wv(v * g))
    return out


def correlator(array, half):
    """A function of a (2 half + 1)-square kernel: the sum over offsets of array(x + offset) kernel(offset),
    the array's size, zero outside it; by FFT, the array's transform made once for every kernel
    (scipy.fft, not scipy.signal.fftconvolve: importing scipy.signal costs ~1 s of a command's start)."""
    rows, cols = array.shape
    size = [fft.next_fast_len(n + 2 * half, real=True) for n in array.shape]
    spectrum = fft.rfft2(array, size)

    def correlate(kernel):
        full = fft.irfft2(spectrum * fft.rfft2(kernel[::-1, ::-1], size), size)
        return full[half : half + rows, half : half + cols]

    return correlate


def stripe_direction(blocks, grain_px, factor=4, weight=None):
    """(direction, reach) of the stripes in a block B: the unit vector (rows, columns) along them, from
    the structure tensor of B's detail (B less its Gaussian mean over a grain diameter), and the
    oriented window's length STRIPE_REACH x grain_px [blocks]; None where that detail has no
    dominant orientation (coherence under STRIPE_COHERENCE: no stripes, or only noise).

    weight (blocks' shape): where the tensor is read, e.g. the fluid blocks (`stripe_weight`): B is
    measured there and interpolated across the grains, where its detail can be anything (a bed lit
    brighter below, where the stripes are deepest, left its fill incoherent there)."""
    detail = blocks - ndimage.gaussian_filter(blocks, grain_px / factor, mode="nearest")
    gy, gx = np.gradient(detail)
    w = np.ones_like(detail) if weight is None else weight
    jxx, jxy, jyy = float(np.sum(w * gx * gx)), float(np.sum(w * gx * gy)), float(np.sum(w * gy * gy))
    total = jxx + jyy
    if total <= 0 or np.hypot(jxx - jyy, 2 * jxy) / total < STRIPE_COHERENCE:
        return None
    across = 0.5 * np.arctan2(2 * jxy, jxx - jyy)  # the gradient's direction (x: columns, y: rows)
    direction = (np.cos(across), -np.sin(across))  # rows, columns: perpendicular to it
    return direction, max(STRIPE_REACH * grain_px / factor, FINE_SCALE)


def stripe_weight(small, blocks):
    """The weight `stripe_direction` reads B's detail with: 1 on the fluid blocks of a frame's block
    means `small` against its block B (`fluid_blocks`), 0 elsewhere; all 1 where none is fluid."""
    fluid = fluid_blocks(small / np.maximum(blocks, 1e-12))
    return fluid.astype(float) if fluid.any() else np.ones_like(small)


def plane_value(m):
    """Value at the centre of the weighted least-squares plane from local_moments (Cramer's rule for
    the constant term of the 3 x 3 normal equations); NaN where ill-posed."""
    s1, sx, sy, sxx, sxy, syy = m["1"], m["x"], m["y"], m["xx"], m["xy"], m["yy"]
    v, vx, vy = m["v"], m["vx"], m["vy"]
    cof_xx = sxx * syy - sxy * sxy
    cof_xy = sx * syy - sxy * sy
    cof_xz = sx * sxy - sxx * sy
    det = s1 * cof_xx - sx * cof_xy + sy * cof_xz
    numerator = v * cof_xx - sx * (vx * syy - sxy * vy) + sy * (vx * sxy - sxx * vy)
    ok = det > 1e-3 * np.maximum(s1, 1e-12) ** 3
    return np.where(ok, numerator / np.where(ok, det, 1.0), np.nan)


def grain_map(image, grain_px, previous=None):
    """(1 - I / B) / contrast: ~0 in the fluid, ~1 inside grains; contrast is measured from the frame.
    `previous`: see fluid_brightness; grain_map_and_background also returns this frame's block B."""
    return grain_map_and_background(image, grain_px, previous)[0]


def grain_map_and_background(image, grain_px, previous=None):
    """(grain map, block B, whether `previous` was kept, contrast) of a frame (see grain_map,
    fluid_brightness, darkness_and_contrast)."""
    full, blocks, carried = fluid_brightness(image, grain_px, previous=previous)
    grain, contrast = darkness_and_contrast(image, full)
    return grain, blocks, carried, contrast


def darkness_map(image, full):
    """(1 - I / B) / contrast (see darkness_and_contrast)."""
    return darkness_and_contrast(image, full)[0]


def darkness_and_contrast(image, full):
    """(grain map (1 - I / B) / contrast, float32; contrast, the darkness 1 - I / B of a whole grain), the
    contrast measured from one pixel in 36 (the median darkness of those darker than half the 99th
    percentile). Where there is no light at all (B = 0) the map is 0: nothing to detect."""
    lit = full > 0
    darkness = np.where(lit, 1.0 - image / np.where(lit, full, 1.0), 0.0)
    sample = darkness[::6, ::6]
    solid = sample > 0.5 * np.percentile(sample, 99)
    contrast = float(np.median(sample[solid])) if solid.any() else 1.0
    return (darkness / max(contrast, 1e-6)).astype(np.float32), contrast
