"""The stripe-following background (issue 34 part 7): the stripes' direction is found from B, and the
oriented fill reproduces what it must exactly."""

import numpy as np
import pytest

from bedarmor.imaging import background as bg


def striped(angle_deg, amplitude=0.3, shape=(90, 300), wavelength=10.0):
    """A block B: a smooth gradient times stripes whose phase runs at angle_deg from the columns axis."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    a = np.deg2rad(angle_deg)
    phase = 2 * np.pi * (cols * np.cos(a) + rows * np.sin(a)) / wavelength
    return (1 + 0.2 * cols / shape[1]) * (1 + amplitude * np.sin(phase))


@pytest.mark.parametrize("angle", [3.0, 80.0, -30.0])
def test_the_stripes_direction_is_found_along_them(angle):
    direction, reach = bg.stripe_direction(striped(angle), grain_px=60.0)
    a = np.deg2rad(angle)
    along = np.array([np.cos(a), -np.sin(a)])  # rows, columns: perpendicular to the phase gradient
    assert abs(np.dot(direction, along)) == pytest.approx(1.0, abs=2e-3)
    assert reach == pytest.approx(bg.STRIPE_REACH * 60.0 / 4)


def test_no_stripes_no_direction():
    rng = np.random.default_rng(1)
    noisy = 1 + 0.2 * np.linspace(0, 1, 300)[None, :] + rng.normal(0, 0.02, (90, 300))
    assert bg.stripe_direction(noisy, grain_px=60.0) is None


def test_the_stripes_are_read_where_the_fluid_is():
    """Stripes at 4 degrees over the upper third of a B whose lower two thirds (a bed, B interpolated
    there) are isotropic noise three times their amplitude: over the whole B they are lost (coherence
    under STRIPE_COHERENCE), over the fluid blocks (those `stripe_weight` gives: EROSION blocks short of
    the bed) found along their true direction."""
    rng = np.random.default_rng(4)
    blocks = striped(4.0, amplitude=0.1)
    bed = np.zeros(blocks.shape, dtype=bool)
    bed[30:] = True
    blocks[bed] = 1 + 0.3 * rng.normal(size=bed.sum())
    assert bg.stripe_direction(blocks, grain_px=60.0) is None
    fluid = np.zeros(blocks.shape)
    fluid[: 30 - bg.EROSION] = 1.0
    direction, _ = bg.stripe_direction(blocks, grain_px=60.0, weight=fluid)
    a = np.deg2rad(4.0)
    assert abs(np.dot(direction, [np.cos(a), -np.sin(a)])) == pytest.approx(1.0, abs=2e-3)


def test_the_fluid_weight_marks_the_blocks_brighter_than_the_grains():
    """`stripe_weight`: 1 on blocks at B's brightness (fluid, less EROSION blocks at each edge), 0 on
    blocks at half of it (grains), and 0 on EROSION blocks at every edge; all ones where nothing is fluid."""
    B = np.ones((40, 60))
    small = B.copy()
    small[20:] = 0.5
    weight = bg.stripe_weight(small, B)
    e = bg.EROSION
    assert weight[e : 20 - e, e:-e].min() == 1.0 and weight[20 - e :].max() == 0.0 and weight[:e].max() == 0.0
    assert np.all(bg.stripe_weight(np.full((40, 60), 0.5), B) == 1.0)


@pytest.mark.parametrize("angle", [0.0, 17.0])
def test_the_oriented_plane_fill_reproduces_a_plane_through_gaps(angle):
    """A plane is reproduced exactly from half its blocks, whatever the window's direction."""
    rows, cols = np.mgrid[0:40, 0:60].astype(float)
    values = 2.0 + 0.03 * rows - 0.01 * cols
    mask = np.random.default_rng(2).random(values.shape) < 0.5
    a = np.deg2rad(angle)
    m = bg.oriented_moments(values, mask.astype(float), (np.cos(a), np.sin(a)), 4.0, 0.8)
    filled = bg.plane_value(m)
    inner = np.isfinite(filled)[5:-5, 5:-5]
    assert inner.mean() > 0.95
    assert np.nanmax(np.abs(filled - values)[5:-5, 5:-5]) < 1e-6


def test_the_oriented_fill_carries_a_stripe_across_a_grain():
    """A grain (masked disk of 12 blocks) on vertical stripes: the oriented fill recovers B inside it as
    well as it follows the stripes in the fluid (a plane across a 10-block sinusoid), the isotropic one
    does not."""
    truth = striped(0.0, amplitude=0.4, shape=(60, 120))
    rows, cols = np.mgrid[0:60, 0:120]
    grain = (rows - 30) ** 2 + (cols - 60) ** 2 < 12**2
    fluid = ~grain
    observed = np.where(grain, 0.5 * truth, truth)
    coarse = bg.coarse_convolution(observed, fluid, 60 / 4)
    stripes = bg.stripe_direction(truth, grain_px=60.0)
    oriented = bg.plane_fill(observed, fluid, coarse, stripes)
    isotropic = bg.plane_fill(observed, fluid, coarse)

    def error(b, where):
        return np.sqrt(np.mean((b / truth - 1)[where] ** 2))

    in_fluid = fluid & (cols > 10) & (cols < 110)
    assert error(oriented, grain) < 1.1 * error(oriented, in_fluid)
    assert error(isotropic, grain) > 5 * error(oriented, grain)


@pytest.mark.parametrize("shape, half", [((37, 53), 4), ((10, 90), 7)])
def test_the_fft_correlator_matches_scipy_signal(shape, half):
    """The oriented window's correlation equals scipy.signal's 'same' convolution with the flipped kernel
    (zero outside the array), for odd and even sizes and a kernel larger than a side."""
    from scipy import signal

    rng = np.random.default_rng(3)
    array, kernel = rng.random(shape), rng.random((2 * half + 1, 2 * half + 1))
    expected = signal.fftconvolve(array, kernel[::-1, ::-1], mode="same")
    np.testing.assert_allclose(bg.correlator(array, half)(kernel), expected, atol=1e-10)


def residue_case(seed=0, shape=(300, 600), angle_deg=3.0, wavelength=40.0, contrast=0.5):
    """A residue of B like the index-matched look's: stripes whose amplitude grows linearly with depth
    (0.01 at the top row, 0.08 at the bottom), read through shot noise over a random 30 % of the pixels
    as fluid and 40 % as whole grains' interiors (I / B = 1 - c there)."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    a = np.deg2rad(angle_deg)
    amplitude = 0.01 + 0.07 * rows / (shape[0] - 1)
    truth = 1 + amplitude * np.sin(2 * np.pi * (cols * np.cos(a) + rows * np.sin(a)) / wavelength)
    draw = rng.uniform(size=shape)
    fluid, solid = draw < 0.3, (draw >= 0.3) & (draw < 0.7)
    ratio = truth * np.where(solid, 1 - contrast, 1.0) * (1 + rng.normal(0, 0.1, shape))
    direction = (np.cos(a), -np.sin(a))  # rows, columns: along the stripes
    return truth, ratio, fluid, solid, contrast, direction


def test_the_stripes_residue_is_read_at_one_pixel_across_them_from_fluid_and_interiors():
    """Against a known residue (8 % deep down, 10 % shot noise a pixel) the factor comes within 0.8 %
    RMS of it with the interiors, which read the same lighting through (1 - c), and 1 % from the
    fluid alone (measured 0.78 %, 0.98 %; the residue itself: 3.5 %)."""
    truth, ratio, fluid, solid, c, direction = residue_case()
    both = bg.stripe_residue(ratio, fluid, solid, c, direction, band_px=60.0)
    fluid_only = bg.stripe_residue(ratio, fluid, np.zeros_like(solid), c, direction, band_px=60.0)
    assert np.sqrt(np.mean((truth - 1) ** 2)) > 0.03
    assert np.sqrt(np.mean((both / truth - 1) ** 2)) < 0.008
    assert np.sqrt(np.mean((fluid_only / truth - 1) ** 2)) < 0.01
    assert both.shape == truth.shape and both.dtype == np.float32


def test_no_samples_no_residue_and_a_right_b_is_left_alone():
    truth, ratio, fluid, solid, c, direction = residue_case(seed=1)
    nothing = np.zeros_like(fluid)
    assert np.all(bg.stripe_residue(ratio, nothing, nothing, c, direction, band_px=60.0) == 1.0)
    exact = np.where(solid, 1 - c, 1.0)  # B already right: I / B is 1 in the fluid, 1 - c inside grains
    assert np.allclose(bg.stripe_residue(exact, fluid, solid, c, direction, band_px=60.0), 1.0, atol=1e-6)


def stripes_between_disks(seed=0, shape=(300, 600), angle_deg=3.0, wavelength=40.0, amplitude=0.3):
    """A deep stripes' residue (30 %) read only in the fluid between random disks of 8-14 px that cover
    86 % of the frame (a packed bed's lower half), through 5 % noise a pixel."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    a = np.deg2rad(angle_deg)
    truth = 1 + amplitude * np.sin(2 * np.pi * (cols * np.cos(a) + rows * np.sin(a)) / wavelength)
    covered = np.zeros(shape, bool)
    for _ in range(900):
        r0, c0, radius = rng.uniform(0, shape[0]), rng.uniform(0, shape[1]), rng.uniform(8, 14)
        covered |= (rows - r0) ** 2 + (cols - c0) ** 2 < radius**2
    ratio = (truth * (1 + rng.normal(0, 0.05, shape))).astype(np.float32)
    return truth, ratio, ~covered, (np.cos(a), -np.sin(a))


def test_the_stripes_residue_is_placed_at_its_bins_centres():
    """Noise-free and read everywhere, the residue comes back to 0.4 % (measured 0.38 %); with each
    1-px bin's mean placed at the bin's edge, not its centre, it was 1.8 % (a half-pixel shift)."""
    truth, _, fluid, direction = stripes_between_disks()
    everywhere = np.ones_like(fluid)
    factor = bg.stripe_residue(truth.astype(np.float32), everywhere, ~everywhere, 0.5, direction, 60.0)
    assert np.sqrt(np.mean((factor / truth - 1) ** 2)) < 0.006


def test_the_stripes_residue_is_bridged_between_the_disks():
    """Between disks a 1-px bin across the stripes often holds under 3 pixels' weight in a band; such
    bins were left uncorrected, so 12 % of the 21 % residue stayed. Read at one pixel's weight and
    bridged across gaps up to 8 px, 7.1 % stays (measured)."""
    truth, ratio, fluid, direction = stripes_between_disks()
    factor = bg.stripe_residue(ratio, fluid, np.zeros_like(fluid), 0.5, direction, 60.0)
    assert np.sqrt(np.mean((truth - 1) ** 2)) > 0.2
    assert np.sqrt(np.mean((factor / truth - 1) ** 2)) < 0.085


def test_a_profile_is_bridged_across_short_gaps_only():
    good = np.array([True, False, False, True] + [False] * 12 + [True, False])
    values = np.array([1.0, 1.6, 0.8])
    profile = bg.bridged(good, values, gap=8)
    np.testing.assert_allclose(profile[:4], [1.0, 1.2, 1.4, 1.6])  # linear across a 3-bin gap
    assert np.all(profile[4:16] == 1.0) and profile[16] == 0.8 and profile[17] == 1.0  # wide gap, end
