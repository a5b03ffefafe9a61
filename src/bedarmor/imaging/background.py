"""Background removal for laser-sheet frames: long-wavelength variation and index-mismatch stripes.

The fluid glows and the grains are dark, so the fluid's brightness B(x, z) is read where there is
fluid and interpolated across the grains by normalized convolution (Knutsson & Westin 1993):
B = G*(I m) / G*(m) with m the fluid mask, at a fine scale that follows the stripes, falling back
to a coarse one inside large grains. The result is a "grain map" g = (1 - I/B) / contrast: about 0
in the fluid and 1 inside grains, whatever the illumination did.
"""

import numpy as np
from scipy import ndimage, sparse


def block_mean(image, factor):
    """Mean over factor x factor blocks (the image is cropped to a multiple of factor)."""
    rows, cols = (s // factor * factor for s in image.shape)
    image = np.asarray(image[:rows, :cols], dtype=np.float32)
    return (
        image.reshape(rows // factor, factor, cols)
        .sum(axis=1)
        .reshape(rows // factor, cols // factor, factor)
        .sum(axis=2)
        / factor**2
    )


def normalized_convolution(values, mask, sigma):
    """G_sigma*(values mask) / G_sigma*(mask): a smooth fill of values from where mask is 1."""
    weight = ndimage.gaussian_filter(mask.astype(float), sigma, truncate=3.0)
    total = ndimage.gaussian_filter(values * mask, sigma, truncate=3.0)
    return total, weight


def fluid_brightness(image, grain_px, factor=4):
    """B(x, z) on the full grid: the fluid's brightness, interpolated across grains.

    grain_px: the largest grain diameter in pixels (sets the envelope and the coarse scale).
    """
    small = block_mean(image, factor).astype(float)
    envelope = ndimage.gaussian_filter(
        ndimage.maximum_filter(small, size=max(int(1.2 * grain_px / factor), 3)), grain_px / factor
    )
    fluid = small > 0.6 * envelope
    fine_total, fine_weight = normalized_convolution(small, fluid, 1.5)
    coarse_total, coarse_weight = normalized_convolution(small, fluid, grain_px / factor)
    blend = 1e-3  # the coarse estimate only matters where the fine one has no support
    brightness = (fine_total + blend * coarse_total) / np.maximum(fine_weight + blend * coarse_weight, 1e-12)
    brightness = np.where(
        fine_weight + coarse_weight > 1e-9,
        brightness,
        np.nanmedian(small[fluid]) if fluid.any() else small.max(),
    )
    rows = upsampling_matrix(image.shape[0], brightness.shape[0], factor)
    cols = upsampling_matrix(image.shape[1], brightness.shape[1], factor)
    return np.asarray(rows @ (cols @ brightness.T).T, dtype=np.float32)


def upsampling_matrix(n_full, n_blocks, factor):
    """Sparse (n_full x n_blocks) linear interpolation from block centres back to pixels (clamped at the
    ends)."""
    position = np.clip((np.arange(n_full) + 0.5) / factor - 0.5, 0, n_blocks - 1)
    low = np.floor(position).astype(int)
    high = np.minimum(low + 1, n_blocks - 1)
    weight = position - low
    rows = np.repeat(np.arange(n_full), 2)
    return sparse.csr_matrix(
        (np.column_stack([1 - weight, weight]).ravel(), (rows, np.column_stack([low, high]).ravel())),
        shape=(n_full, n_blocks),
    )


def grain_map(image, grain_px):
    """(1 - I / B) / contrast: ~0 in the fluid, ~1 inside grains; contrast is measured from the frame."""
    darkness = 1.0 - image / fluid_brightness(image, grain_px)
    sample = darkness[::3, ::3]  # statistics of the grain level from every ninth pixel
    solid = sample > 0.5 * np.percentile(sample, 99)
    contrast = np.median(sample[solid]) if solid.any() else 1.0
    return (darkness / max(contrast, 1e-6)).astype(np.float32)
