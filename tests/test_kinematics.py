"""Kinematics against simulated tracks with known drift and diffusivity, trackpy, and published numbers."""

import warnings

import numpy as np
import pandas as pd
import pytest
import trackpy

from bedarmor.cli import main
from bedarmor.measure import kinematics as kin
from bedarmor.measure.synthetic import random_walk_tracks

DT = 1 / 24  # s, the paper's video rate


def test_msd_equals_trackpy_with_gaps():
    tracks = random_walk_tracks(60, 300, DT, D=3e-6, u_z=1e-3, seed=1)
    tracks = tracks.drop(tracks.sample(frac=0.15, random_state=2).index)  # gaps in every track
    ours = kin.individual_msd(tracks, max_lag=50)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # trackpy 0.7's own pandas deprecation warnings
        theirs = trackpy.imsd(tracks, mpp=1.0, fps=1 / DT, max_lagtime=50, pos_columns=["z"])
    np.testing.assert_allclose(ours.to_numpy(), theirs.to_numpy(), rtol=1e-10)
    np.testing.assert_allclose(ours.index, theirs.index, rtol=1e-12)


def test_msd_recovers_drift_and_diffusivity():
    D, u = 3.38e-6, 1.51e-3  # the paper's measured D_z and u_z (mm^2/s and mm/s in SI)
    tracks = random_walk_tracks(400, 1200, DT, D=D, u_z=u, seed=3)
    msd = kin.msd_by_depth(tracks, [-1.0, 1.0], max_lag=240)
    fit = kin.fit_msd(msd["lag"].values, msd["msd"].values[0], (DT, 10.0))
    assert fit.D_z == pytest.approx(D, rel=0.03)
    assert fit.u_z == pytest.approx(u, rel=0.03)
    assert kin.peclet(fit.u_z, fit.D_z) == pytest.approx(u * 3e-3 / D, rel=0.05)


def test_local_exponent_is_one_for_diffusion_and_two_for_advection():
    diffusive = kin.msd_by_depth(random_walk_tracks(300, 600, DT, D=1e-6, seed=5), [-1, 1], max_lag=100)
    assert np.nanmean(diffusive["local_exponent"].values[0, 5:]) == pytest.approx(1.0, abs=0.05)
    ballistic = kin.msd_by_depth(
        random_walk_tracks(50, 600, DT, D=1e-12, u_z=1e-3, seed=5), [-1, 1], max_lag=100
    )
    assert np.nanmean(ballistic["local_exponent"].values[0, 5:]) == pytest.approx(2.0, abs=0.02)


def test_depth_bins_separate_populations():
    shallow = random_walk_tracks(100, 120, DT, D=1e-6, z0=0.021, seed=6)
    deep = random_walk_tracks(100, 120, DT, D=1e-8, z0=0.005, seed=7).assign(
        particle=lambda t: t["particle"] + 1000
    )
    msd = kin.msd_by_depth(pd.concat([shallow, deep]), [-0.02, 0.009, 0.03], max_lag=30, z_s=0.022)
    assert list(msd["n_tracks"].values) == [100, 100]
    for k, D in enumerate([1e-6, 1e-8]):
        assert kin.fit_msd(msd["lag"].values, msd["msd"].values[k], (DT, 2.0)).D_z == pytest.approx(
            D, rel=0.06
        )


def test_velocity_profiles_recover_a_known_shear_flow():
    rng = np.random.default_rng(8)
    n, frames = 600, 40
    z0 = rng.uniform(0.0, 0.02, n)
    u_x = lambda z: 0.05 * np.exp(300 * (z - 0.02))  # m/s
    large = rng.random(n) < 0.5
    u_z = np.where(large, 2e-4, -1e-4)
    t = np.arange(frames) * DT
    z = z0[:, None] + u_z[:, None] * t + rng.normal(0, 2e-6, (n, frames))
    x = u_x(z0)[:, None] * t
    tracks = pd.DataFrame(
        {
            "frame": np.tile(np.arange(frames), n),
            "t": np.tile(t, n),
            "x": x.ravel(),
            "z": z.ravel(),
            "d": np.repeat(np.where(large, 3e-3, 1.5e-3), frames),
            "species": np.repeat(np.where(large, "large", "small"), frames),
            "particle": np.repeat(np.arange(n), frames),
        }
    )
    profiles = kin.velocity_profiles(tracks, 2e-3, (0.0, 0.02))
    inside = profiles["n_u_x"] > 0
    # the bin mean of u_x over uniformly spread grains is the bin average of the exponential
    edges = np.arange(0, 0.0201, 2e-3)
    exact = 0.05 / 300 * (np.exp(300 * (edges[1:] - 0.02)) - np.exp(300 * (edges[:-1] - 0.02))) / 2e-3
    np.testing.assert_allclose(profiles["u_x"][inside], exact[inside], rtol=0.25)
    z_scores = (profiles["u_z_l"] - 2e-4) / profiles["u_z_l_se"]
    assert np.all(np.abs(z_scores) < 4)
    np.testing.assert_allclose(profiles["u_z_s"], -1e-4, rtol=0.02)


def test_center_of_mass_separation_and_q():
    q_l, q_s = 2e-5, -1e-5
    large = random_walk_tracks(200, 100, 1.0, D=1e-10, u_z=q_l, z0=0.01, species="large", seed=9)
    small = random_walk_tracks(400, 100, 1.0, D=1e-10, u_z=q_s, z0=0.01, species="small", seed=10)
    com = kin.center_of_mass(pd.concat([large, small.assign(particle=small["particle"] + 1000)]))
    assert com["separation"].iloc[0] == 0.0
    q = kin.segregation_velocity(com, (0.0, 50.0))
    assert q.value == pytest.approx(q_l - q_s, rel=0.01)


@pytest.mark.parametrize("t1", [7.3, 12.0, 25.5])
def test_q_is_the_separation_rate_inside_its_window_and_nowhere_else(t1):
    """Issue 34 part 9: q's window end was caught only by a golden text. A separation that rises at
    3e-5 m/s until t1 and at 1e-6 m/s after: q over (0, t1) is the first rate to round-off, its window
    is (0, t1), and one sample more or less at the end would bend it."""
    t = np.arange(0.0, 40.0, 0.1)
    separation = np.where(t <= t1, 3e-5 * t, 3e-5 * t1 + 1e-6 * (t - t1))
    com = pd.DataFrame({"separation": separation}, index=pd.Index(t, name="t"))
    q = kin.segregation_velocity(com, (0.0, t1))
    assert q.value == pytest.approx(3e-5, rel=1e-9) and (q.t_start, q.t_end) == (0.0, t1)
    longer = kin.segregation_velocity(com, (0.0, t1 + 0.25))  # two samples of the slow rate more
    assert longer.value < 3e-5 * (1 - 1e-4)


def test_velocity_fit_recovers_beta_within_two_percent():
    rng = np.random.default_rng(11)
    z_s, z_c, H = 0.02325, 0.0135, 0.02325
    beta, gamma = 13.0 / H, 2.0 / H  # the paper's beta for 4.1 tau*_cs, creep decays slower
    z = np.linspace(0.001, z_s, 60)
    u = 0.06 * np.exp(np.where(z >= z_c, beta * (z - z_s), beta * (z_c - z_s) + gamma * (z - z_c)))
    noisy = u * np.exp(rng.normal(0, 0.03, z.size))
    fit = kin.fit_velocity_profile(z, noisy, z_s)
    assert fit.beta_hat == pytest.approx(13.0, rel=0.02)
    assert fit.z_c == pytest.approx(z_c, abs=1.5e-3)
    assert fit.U_s == pytest.approx(0.06, rel=0.05)


def test_paper_peclet_and_bulk_ratio():
    # paper: u_z = 1.51 mm/s, D_z = 3.38 mm^2/s give Pe = 1.3 and S_rn/D_rn = 140 (with beta = 13, H = 15.5
    # d_s)
    pe = kin.peclet(1.51e-3, 3.38e-6)
    assert pe == pytest.approx(1.3, abs=0.05)
    assert kin.bedload_ratio(pe, 13.0, 15.5 * 1.5e-3) == pytest.approx(140, rel=0.05)


def synthetic_tracks(path):
    """Parquet tracks of 300 grains over 120 frames: large rise at 1e-4, small sink at 5e-5 m/s,
    x advected by an exponential profile below z = 0.02 m. Returns (path, times)."""
    rng = np.random.default_rng(12)
    n, frames = 300, 120
    z0 = rng.uniform(0.0015, 0.02, n)
    large = rng.random(n) < 0.4
    t = np.arange(frames) * DT
    z = (
        z0[:, None]
        + np.where(large, 1e-4, -5e-5)[:, None] * t
        + np.cumsum(rng.normal(0, 1e-5, (n, frames)), axis=1)
    )
    x = (0.05 * np.exp(300 * (z0 - 0.02)))[:, None] * t + rng.uniform(0, 0.1, n)[:, None]
    tracks = pd.DataFrame(
        {
            "frame": np.tile(np.arange(frames), n),
            "t": np.tile(t, n),
            "x": x.ravel(),
            "z": z.ravel(),
            "d": np.repeat(np.where(large, 3e-3, 1.5e-3), frames),
            "species": np.repeat(np.where(large, "large", "small"), frames),
            "particle": np.repeat(np.arange(n), frames),
        }
    )
    tracks.to_parquet(path)
    return path, t


def test_analyze_kinematics_cli_writes_everything(tmp_path):
    tracks, t = synthetic_tracks(tmp_path / "tracks.parquet")
    assert (
        main(
            [
                "analyze",
                "kinematics",
                str(tracks),
                "-o",
                str(tmp_path / "out"),
                "--z-s",
                "0.02",
                "--max-lag",
                "40",
            ]
        )
        == 0
    )
    for name in (
        "profiles.csv",
        "com.csv",
        "msd.nc",
        "msd_fit.csv",
        "velocity_fit.json",
        "msd.png",
        "profiles.png",
    ):
        assert (tmp_path / "out" / name).stat().st_size > 0
    com = pd.read_csv(tmp_path / "out" / "com.csv")
    assert com["separation"].iloc[-1] == pytest.approx(1.5e-4 * t[-1], rel=0.1)


def test_analyze_kinematics_bins_follow_the_grain_size(tmp_path):
    """--d-small sets the default profile bins (d_s/2) and MSD depth bins (d_s)."""
    import xarray as xr

    tracks, _ = synthetic_tracks(tmp_path / "tracks.parquet")
    common = ["analyze", "kinematics", str(tracks), "--z-s", "0.02", "--max-lag", "40", "-o"]
    assert main([*common, str(tmp_path / "out")]) == 0
    assert main([*common, str(tmp_path / "big"), "--d-small", "3e-3", "--d-large", "6e-3"]) == 0
    for folder, d_small in (("out", 1.5e-3), ("big", 3e-3)):
        profiles = pd.read_csv(tmp_path / folder / "profiles.csv")
        assert np.diff(np.unique(profiles["z"])).min() == pytest.approx(d_small / 2)
        depths = xr.open_dataset(tmp_path / folder / "msd.nc")["depth"].values
        assert np.diff(depths) == pytest.approx(np.full(depths.size - 1, d_small))
    assert main([*common, str(tmp_path / "bad"), "--d-small", "3e-3", "--d-large", "2e-3"]) == 2


def ar1(rng, n, rho, sigma):
    noise = rng.normal(0, sigma, n)
    e = np.empty(n)
    e[0] = noise[0] / np.sqrt(1 - rho**2)
    for i in range(1, n):
        e[i] = rho * e[i - 1] + noise[i]
    return e


def test_q_error_matches_the_scatter_of_a_random_walk_with_drift():
    """Z_CM of many diffusing grains is a random walk with drift: over many such series the
    scatter of q is the truth; the error q carries matches it within 20 %, OLS is far too small."""
    rng = np.random.default_rng(3)
    t = np.arange(400) * 0.02
    walks = [
        0.5 * t + np.cumsum(np.concatenate([[0.0], rng.normal(0, 0.05, t.size - 1)])) for _ in range(400)
    ]
    fits = np.array([kin.drift_rate(t, y) for y in walks])
    truth = fits[:, 0].std(ddof=1)
    assert fits[:, 0].mean() == pytest.approx(0.5, abs=3 * truth / np.sqrt(len(fits)))
    assert fits[:, 1].mean() == pytest.approx(truth, rel=0.2)
    assert fits[:, 2].mean() < 0.6 * truth


def test_q_error_is_conservative_for_a_line_with_ar1_noise():
    """A line plus stationary AR(1) noise (rho 0.7): the error is never too small (it is the error
    of the endpoint rate, the scatter of which is the truth here)."""
    rng = np.random.default_rng(4)
    x = np.linspace(0, 10, 400)
    fits = np.array([kin.drift_rate(x, 0.5 * x + ar1(rng, x.size, 0.7, 1.0)) for _ in range(400)])
    truth = fits[:, 0].std(ddof=1)
    assert fits[:, 1].mean() >= 0.9 * truth
    assert fits[:, 2].mean() < truth


def test_profile_errors_cover_grains_that_move_together():
    """Every grain of a bin shares a slowly varying common velocity (a creeping bed moves as a block)
    plus its own noise. Over many records the scatter of the bin mean is the truth; errors that treat
    tracks as independent miss the common part, the time-clustered error covers it."""
    rng = np.random.default_rng(8)
    n_tracks, n_frames, dt = 100, 400, 0.01
    means, errors, track_only = [], [], []
    for _ in range(150):
        common = ar1(rng, n_frames, 0.95, 0.1)  # correlated over ~20 frames, shorter than a time block
        vx = common[None, :] + rng.normal(0, 0.5, (n_tracks, n_frames))
        tracks = pd.DataFrame(
            {
                "frame": np.tile(np.arange(n_frames), n_tracks),
                "t": np.tile(np.arange(n_frames) * dt, n_tracks),
                "x": 0.0,
                "z": 0.005,
                "d": 3e-3,
                "species": "large",
                "particle": np.repeat(np.arange(n_tracks), n_frames),
                "vx": vx.ravel(),
                "vz": 0.0,
            }
        )
        profile = kin.velocity_profiles(tracks, 0.01, (0.0, 0.01))
        means.append(profile["u_x"].iloc[0])
        errors.append(profile["u_x_se"].iloc[0])
        _, se, _ = kin.clustered_mean(
            np.zeros(len(tracks), int), tracks["vx"].to_numpy(), tracks["particle"].to_numpy(), 1
        )
        track_only.append(se[0])
    truth = np.std(means, ddof=1)
    assert np.mean(track_only) < 0.2 * truth
    assert 0.5 * truth < np.mean(errors) < 1.5 * truth  # measured 0.75 x: ten blocks of a 20-frame memory


def test_the_msd_window_measures_the_msd_over_that_span_only():
    """A bed whose large grains diffuse at D1 for the first 240 frames and at 4 D1 after: the MSD
    over the first window recovers D1, over the whole record it does not."""
    D1, n = 2e-7, 240
    first = random_walk_tracks(200, n, DT, D=D1, u_x=1e-3, seed=11)
    later = random_walk_tracks(200, n, DT, D=4 * D1, u_x=1e-3, seed=12)
    last_z = first.groupby("particle")["z"].last()
    later = later.assign(
        frame=later["frame"] + n, t=later["t"] + n * DT, z=later["z"] - 0.01 + later["particle"].map(last_z)
    )
    small = random_walk_tracks(50, 2 * n, DT, D=D1, species="small", seed=13)
    tracks = pd.concat([first, later, small.assign(particle=small["particle"] + 1000)], ignore_index=True)
    window = (0.0, (n - 1) * DT)
    ours = kin.analyze(tracks, z_s=0.02, depth_step=0.02, max_lag=60, z_bottom=0.0, msd_window=window)
    whole = kin.analyze(tracks, z_s=0.02, depth_step=0.02, max_lag=60, z_bottom=0.0)
    assert ours.windows["msd"] == pytest.approx(window)
    lag, populated = ours.msd["lag"].values, ours.msd["n_tracks"].values > 0
    fit = kin.fit_msd(lag, ours.msd["msd"].values[populated][0], (DT, 60 * DT))
    fit_whole = kin.fit_msd(lag, whole.msd["msd"].values[populated][0], (DT, 60 * DT))
    assert fit.D_z == pytest.approx(D1, rel=0.1)
    assert fit_whole.D_z > 1.8 * D1  # the later, faster half counts there


def test_a_dem_record_longer_than_the_msd_span_is_read_over_its_first_12_s():
    from bedarmor.dem.measurement import MSD_SPAN, msd_window_of

    assert MSD_SPAN == 12.0
    assert msd_window_of(pd.DataFrame({"t": [0.0, 5.0]})) is None
    assert msd_window_of(pd.DataFrame({"t": [0.0, 60.0]})) == (0.0, 12.0)
    assert msd_window_of(pd.DataFrame({"t": [3.0, 60.0]})) == (3.0, 15.0)
