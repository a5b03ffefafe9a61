"""The image pipeline against rendered ground truth (DEM bed of the tiny preset, cut by a laser sheet)."""

import json

import imageio.v3 as iio
import numpy as np
import pandas as pd
import pytest
import tifffile

from bedarmor.cli import main
from bedarmor.errors import InputError
from bedarmor.imaging import classify as cl
from bedarmor.imaging import motion, score
from bedarmor.imaging.background import grain_map
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.detect import detect_frame
from bedarmor.imaging.frames import FrameSource, frame_times
from bedarmor.imaging.pipeline import FrameErrors, detect_record, detections_table, settings_for
from bedarmor.imaging.render import Look, illumination, render, render_frame
from bedarmor.measure import stereology as st
from bedarmor.physics import D_SMALL

CAL = Calibration(px_per_mm=20.0, bottom_row=330.0)
SHAPE = (340, 1200)


@pytest.fixture(scope="module")
def bed(tiny_dem):
    config, _, frames = tiny_dem
    return config, frames[~frames["driven"] & (frames["frame"] >= 20)]


def rendered(bed, look):
    config, particles = bed
    return render(particles, config.width_y / 2, CAL, SHAPE, look=look, x_period=config.length_x)


def detect_all(frames, truth):
    settings = settings_for(CAL)
    numbers = sorted(truth["frame"].unique())
    return pd.concat(
        [detect_frame(image, settings).assign(frame=n) for n, image in zip(numbers, frames)],
        ignore_index=True,
    )


def test_rendered_disks_have_their_exact_area():
    section = pd.DataFrame({"x": [0.01, 0.03], "z": [0.008, 0.008], "d": [3e-3, 1.5e-3]})
    image = render_frame(section, CAL, SHAPE, Look(blur=0.0, contrast=1.0))
    covered = (1 - image).sum()
    assert covered == pytest.approx(np.pi * (30**2 + 15**2), rel=2e-3)


def test_calibration_round_trip_and_refusal():
    column, row = CAL.to_pixels(0.012, 0.004)
    assert (column, row) == pytest.approx((240.0, 250.0))
    assert CAL.to_metres(column, row) == pytest.approx((0.012, 0.004))
    with pytest.raises(InputError, match="spans 3.0 px"):
        Calibration(px_per_mm=2.0, bottom_row=0).check(1.5e-3)
    for row in (-5.0, float("nan"), float("inf")):  # above the image every grain had z < 0, exit 0
        with pytest.raises(InputError, match="channel bottom's row"):
            Calibration(px_per_mm=20.0, bottom_row=row).check(1.5e-3)
    assert Calibration(px_per_mm=20.0, bottom_row=-0.5).check(1.5e-3)  # the first row's top edge


def test_block_values_are_interpolated_linearly_between_block_centres():
    """background.upsampled against np.interp along each axis (block centres at (k + 1/2) f - 1/2 px,
    held flat beyond the first and last)."""
    from bedarmor.imaging.background import upsampled

    blocks = np.random.default_rng(3).random((9, 13)) * 100
    shape, factor = (38, 51), 4  # not multiples of the factor: the clamped edges are exercised
    centres = lambda n: (np.arange(n) + 0.5) * factor - 0.5
    along_x = np.array([np.interp(np.arange(shape[1]), centres(13), row) for row in blocks])
    expected = np.array([np.interp(np.arange(shape[0]), centres(9), col) for col in along_x.T]).T
    result = upsampled(blocks, shape, factor)
    assert result.dtype == np.float32 and result.shape == shape
    np.testing.assert_allclose(result, expected, rtol=1e-6)


def test_background_removal_recovers_the_clean_grain_map(bed):
    look = Look.realistic()
    noisy, _ = rendered(bed, look)
    clean, _ = rendered(bed, Look(blur=look.blur, contrast=look.contrast))
    truth = (1 - clean[0]) / look.contrast
    error = grain_map(noisy[0], 60) - truth
    assert np.sqrt(np.mean(error**2)) < 0.1  # mostly shot noise (about 0.07 at 400 photons)
    assert abs(np.mean(error)) < 0.02
    assert np.ptp(illumination(SHAPE, look)) > 0.5  # the illumination really did vary


@pytest.mark.parametrize("look, recall, centre", [(Look.clean(), 0.99, 0.1), (Look.realistic(), 0.97, 0.2)])
def test_detection_meets_its_accuracy_goals(bed, look, recall, centre):
    frames, truth = rendered(bed, look)
    found = detect_all(frames[:3], truth[truth["frame"] <= truth["frame"].min() + 2])
    scores, _, _ = score.detection_scores(
        truth[truth["frame"] <= truth["frame"].min() + 2], found, SHAPE, CAL.px_per_m, 4.0
    )
    assert scores["n_truth"] > 600
    assert scores["recall"] >= recall and scores["precision"] >= recall
    assert scores["centre_rms_px"] <= centre
    assert scores["diameter_rms_px"] <= 0.5


def test_cut_statistics_match_the_closed_form():
    assert st.cut_number_fraction_below(1.5e-3, 1.38e-3) == pytest.approx(
        1 - 0.392, abs=1e-3
    )  # 39 % look larger
    assert 1 - st.cut_area_fraction_below(1.5e-3, 1.38e-3) == pytest.approx(0.558, abs=1e-3)
    rng = np.random.default_rng(0)
    y = rng.uniform(0, 1.5e-3, 200000)  # cuts of a large sphere at uniform distance from its centre
    apparent = 2 * np.sqrt(1.5e-3**2 - y**2)
    area = apparent**2
    assert st.cut_area_fraction_below(3e-3, 1.6e-3) == pytest.approx(
        area[apparent < 1.6e-3].sum() / area.sum(), abs=2e-3
    )


def test_concentration_from_detections_matches_the_true_species(bed):
    frames, truth = rendered(bed, Look.realistic())
    found = detect_all(frames, truth)

    def rms(threshold):
        table = pd.concat(
            [detections_table(part, n, float(n), CAL, threshold) for n, part in found.groupby("frame")]
        )
        table.attrs["species_threshold"] = threshold
        correct = threshold if threshold >= D_SMALL else None  # the correction holds only at or above d_s
        return score.concentration_rms(table, truth, CAL, SHAPE, 7.5e-4, cut_threshold=correct)[0]

    assert rms(cl.default_threshold(0.4 / CAL.px_per_m)) < 0.05
    assert rms(cl.PAPER_THRESHOLD) > 0.15  # the paper's 1.38 mm counts most small-grain area as large


def test_tracking_recovers_the_true_links(bed):
    frames, truth = rendered(bed, Look.realistic())
    found = detect_all(frames, truth)
    interval = float(np.median(np.diff(np.unique(truth["t"]))))
    binary = np.stack(
        [motion.binary_image(found[found["frame"] == n], SHAPE) for n in sorted(found["frame"].unique())]
    )
    profile = motion.velocity_profile(binary, interval, CAL)
    tracks = motion.track(found, 8.0, profile, frame_interval=interval, calibration=CAL)
    scores, matches, scored = score.detection_scores(truth, found, SHAPE, CAL.px_per_m, 4.0)
    recovered, n_links = score.link_recovery(truth, tracks, matches, scored)
    assert n_links > 1000 and recovered >= 0.95


def sheared_section(scale, frames=12, interval=0.02, calibration=CAL, shape=SHAPE):
    """(frames, speed) of a random bidisperse section (1.5 and 3 mm grains, 16 mm deep, all sizes
    times `scale`) advected by a gentle bed-load profile speed(z) [m/s], rendered every interval [s]."""
    rng = np.random.default_rng(3)
    n = 900
    section = pd.DataFrame(
        {
            "x": rng.uniform(-0.01, 0.07, n) * scale,
            "z": rng.uniform(0.0, 0.016, n) * scale,
            "d": np.where(rng.random(n) < 0.3, 3e-3, 1.5e-3) * scale,
        }
    )
    speed = lambda z: 0.02 * scale * np.exp(150 / scale * (z - 0.016 * scale))  # noqa: E731
    images = [
        render_frame(
            section.assign(x=section["x"] + speed(section["z"]) * interval * k),
            calibration,
            shape,
            Look.realistic(),
            seed=k,
        )
        for k in range(frames)
    ]
    return images, speed


def median_relative_error(profile, speed, z_low, z_high):
    rows = (profile.index > z_low) & (profile.index < z_high)
    truth = speed(profile.index.to_numpy()[rows])
    return np.median(np.abs(profile["u_x"].to_numpy()[rows] - truth) / truth)


def test_velocimetry_recovers_a_known_shear_profile():
    frames, speed = sheared_section(1.0)
    profile = motion.velocity_profile([grain_map(f, 60) for f in frames], 0.02, CAL)
    assert median_relative_error(profile, speed, 0.004, 0.015) < 0.05


def test_record_velocimetry_of_other_grains_at_another_scale(tmp_path):
    """Grains twice the paper's (3 and 6 mm) at 8 px/mm, the grain maps scaled by d_large.

    The realistic look's fixed stripes (60 px) survive in these grain maps and correlate at zero
    shift: the default centroid reads 10 % low here (3 % at the paper's scale), the peak 3 %.
    With the paper's d_large (maps made with blocks half the grains' size) the centroid reads 29 %
    low; the peak is insensitive to it (3 %)."""
    calibration = Calibration(px_per_mm=8.0, bottom_row=262.0)
    frames, speed = sheared_section(2.0, calibration=calibration, shape=(272, 1200))
    tifffile.imwrite(tmp_path / "stack.tif", (np.stack(frames) * 30000).astype(np.uint16))
    times = np.arange(len(frames)) * 0.02
    source = FrameSource([tmp_path / "stack.tif"])

    def error(**options):
        profile = motion.record_velocity_profile(source, times, calibration, **options)
        return median_relative_error(profile, speed, 0.008, 0.030)

    assert error(d_large=6e-3, estimator="peak") < 0.05
    assert error(d_large=6e-3) < 0.12
    assert error() > 0.2


def tiff_frames(folder, bed, n):
    """The first n clean renders of the bed as 16-bit TIFF files in folder; their paths."""
    frames, _ = rendered(bed, Look.clean())
    paths = [folder / f"frame-{k:03d}.tif" for k in range(n)]
    for path, image in zip(paths, frames):
        tifffile.imwrite(path, (image * 30000).astype(np.uint16))
    return paths


def test_detect_record_names_a_bad_frame_and_resumes(tmp_path, bed):
    paths = tiff_frames(tmp_path, bed, 5)
    paths[2].write_bytes(paths[2].read_bytes()[:200])  # truncated
    times = frame_times(5, fps=50.0)
    with pytest.raises(FrameErrors, match="1 frame\\(s\\) could not be read") as error:
        detect_record(paths, CAL, times, tmp_path / "det.parquet", workers=2, chunk=2, progress=False)
    assert "frame-002.tif" in str(error.value)
    table = pd.read_parquet(tmp_path / "det.parquet")
    assert sorted(table["frame"].unique()) == [0, 1, 3, 4]
    # a rerun resumes: finished chunks are not redone
    parts = tmp_path / "det.parts"
    stamp = {p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.parquet")}
    (parts / "chunk-000002.parquet").unlink()
    with pytest.raises(FrameErrors):
        detect_record(paths, CAL, times, tmp_path / "det.parquet", workers=1, chunk=2, progress=False)
    again = {p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.parquet")}
    assert again["chunk-000000.parquet"] == stamp["chunk-000000.parquet"]
    assert "chunk-000002.parquet" in again


def test_detect_record_never_reuses_chunks_of_other_frames_or_settings(tmp_path, bed):
    """Issue 23: a rerun with another threshold, or other frames, into the same output redoes the
    chunks instead of returning the old ones under the new settings."""
    paths = tiff_frames(tmp_path, bed, 4)
    bad = tmp_path / "frame-009.tif"
    bad.write_bytes(b"not a tiff")  # keeps the chunks on disk after the run, as a kill would
    output, parts = tmp_path / "det.parquet", tmp_path / "det.parts"
    with pytest.raises(FrameErrors):
        detect_record(
            [*paths, bad], CAL, frame_times(5, fps=50.0), output, workers=1, chunk=2, progress=False
        )
    first = {p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.parquet")}
    with pytest.raises(FrameErrors):
        detect_record(
            [*paths, bad],
            CAL,
            frame_times(5, fps=50.0),
            output,
            threshold=2.2e-3,
            workers=1,
            chunk=2,
            progress=False,
        )
    redone = {p.name: p.stat().st_mtime_ns for p in parts.glob("chunk-*.parquet")}
    assert all(redone[name] != first[name] for name in first)
    table = pd.read_parquet(output)
    assert (table.loc[table["species"] == "large", "d"] > 2.2e-3).all()
    # other frames (the first two only, no bad one): their detections, not the previous run's
    table = detect_record(
        paths[:2], CAL, frame_times(2, fps=50.0), output, workers=1, chunk=2, progress=False
    )
    assert sorted(table["frame"].unique()) == [0, 1] and not parts.exists()


def test_a_record_measures_its_optics_once_not_per_chunk(tmp_path, bed, monkeypatch):
    """Issue 24: the edge model and the first background are measured once per record (on its first
    frame, detected twice there) and handed to every chunk, so a chunk's first frame is detected once
    and gives what it gives in one long chunk."""
    import bedarmor.imaging.detect as detect

    calls = {"measure_edge": 0, "grain_map_around": 0}
    for name in calls:
        original = getattr(detect, name)

        def counted(*args, _original=original, _name=name, **kwargs):
            calls[_name] += 1
            return _original(*args, **kwargs)

        monkeypatch.setattr(detect, name, counted)
    paths = tiff_frames(tmp_path, bed, 6)
    times = frame_times(6, fps=50.0)
    chunked = detect_record(paths, CAL, times, tmp_path / "a.parquet", workers=1, chunk=2, progress=False)
    assert calls == {"measure_edge": 2, "grain_map_around": 1}  # per chunk it was 6 and 3
    edges = json.loads(chunked.attrs["edge_models"])
    assert len(edges) == 3 and edges[0] == edges[1] == edges[2] and edges[0]["grains"] > 0
    whole = detect_record(paths, CAL, times, tmp_path / "b.parquet", workers=1, chunk=6, progress=False)
    assert len(chunked) == len(whole)
    shift = np.hypot(*(chunked[["x_px", "y_px"]].to_numpy() - whole[["x_px", "y_px"]].to_numpy()).T)
    assert shift.max() < 0.05


def test_frame_sources_read_stacks_and_times(tmp_path):
    stack = np.random.default_rng(0).integers(0, 60000, (4, 30, 40)).astype(np.uint16)
    tifffile.imwrite(tmp_path / "stack.tif", stack, photometric="minisblack")
    source = FrameSource([tmp_path / "stack.tif"])
    assert len(source) == 4 and source.kind == "stack"
    np.testing.assert_array_equal(source[3], stack[3].astype(np.float32))
    (tmp_path / "t.csv").write_text("t\n0\n0.5\n1.0\n2.0\n")
    np.testing.assert_allclose(frame_times(4, times_file=tmp_path / "t.csv"), [0, 0.5, 1.0, 2.0])
    with pytest.raises(InputError, match="must hold 5 increasing times"):
        frame_times(5, times_file=tmp_path / "t.csv")
    video = np.repeat((np.random.default_rng(1).random((5, 32, 48, 1)) * 255).astype(np.uint8), 3, axis=3)
    iio.imwrite(tmp_path / "clip.mp4", video, fps=24, plugin="pyav", codec="libx264")
    clip = FrameSource([tmp_path / "clip.mp4"])
    assert len(clip) == 5 and clip[4].shape == (32, 48)


def render_with_cli(tmp_path, config, particles, calibration):
    """`images render` of particles into tmp_path/r (340 x 600 px, the cell tiled in x); the frame paths."""
    particles.to_parquet(tmp_path / "bed.parquet")
    command = [
        "images",
        "render",
        str(tmp_path / "bed.parquet"),
        "-o",
        str(tmp_path / "r"),
        "--y0",
        str(config.width_y / 2),
        "--shape",
        "340",
        "600",
        "--x-period",
        str(config.length_x),
        *calibration,
    ]
    assert main(command) == 0
    return sorted(str(p) for p in (tmp_path / "r" / "frames").glob("*.tif"))


def test_images_cli_end_to_end(tmp_path, bed):
    config, particles = bed
    calibration = ["--px-per-mm", "20", "--bottom-row", "330"]
    frames = render_with_cli(tmp_path, config, particles[particles["frame"] <= 23], calibration)
    times = ["--times", str(tmp_path / "r" / "times.csv")]
    assert (
        main(
            [
                "images",
                "detect",
                *frames,
                "-o",
                str(tmp_path / "det.parquet"),
                *calibration,
                *times,
                "--quiet",
                "--workers",
                "1",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "images",
                "velocity",
                *frames,
                "-o",
                str(tmp_path / "u.csv"),
                *calibration,
                *times,
                "--detections",
                str(tmp_path / "det.parquet"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "images",
                "track",
                str(tmp_path / "det.parquet"),
                "-o",
                str(tmp_path / "tracks.parquet"),
                "--profile",
                str(tmp_path / "u.csv"),
            ]
        )
        == 0
    )
    assert (
        main(["analyze", "concentration", str(tmp_path / "det.parquet"), "-o", str(tmp_path / "phi.nc")]) == 0
    )
    assert pd.read_parquet(tmp_path / "tracks.parquet")["particle"].nunique() > 50
    assert (
        main(
            [
                "images",
                "detect",
                *frames,
                "-o",
                str(tmp_path / "x.parquet"),
                "--px-per-mm",
                "2",
                "--bottom-row",
                "0",
                "--fps",
                "24",
            ]
        )
        == 2
    )


def test_detect_record_on_a_dask_cluster(tmp_path, bed):
    distributed = pytest.importorskip("dask.distributed")
    frames, truth = rendered(bed, Look.clean())
    paths = []
    for k, image in enumerate(frames[:3]):
        paths.append(tmp_path / f"frame-{k:03d}.tif")
        tifffile.imwrite(paths[-1], (image * 30000).astype(np.uint16))
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        table = detect_record(
            paths,
            CAL,
            frame_times(3, fps=50.0),
            tmp_path / "det.parquet",
            chunk=1,
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    assert sorted(table["frame"].unique()) == [0, 1, 2] and len(table) > 500


def test_detect_defaults_to_the_papers_24_hz_and_the_image_bottom_and_names_pixel_columns(tmp_path, bed):
    config, particles = bed
    frames = render_with_cli(
        tmp_path, config, particles[particles["frame"] <= particles["frame"].min() + 1], ["--px-per-mm", "20"]
    )
    common = ["images", "detect", *frames, "--px-per-mm", "20", "--quiet", "--workers", "1"]
    assert main([*common, "-o", str(tmp_path / "default.parquet")]) == 0
    assert (
        main([*common, "-o", str(tmp_path / "explicit.parquet"), "--bottom-row", "339.5", "--fps", "24"]) == 0
    )
    default, explicit = (
        pd.read_parquet(tmp_path / "default.parquet"),
        pd.read_parquet(tmp_path / "explicit.parquet"),
    )
    pd.testing.assert_frame_equal(default, explicit)
    assert sorted(default["t"].unique()) == pytest.approx([0.0, 1 / 24])
    np.testing.assert_allclose(default["x_px"], default["column"])
    np.testing.assert_allclose(default["y_px"], default["row"])
    np.testing.assert_allclose(default["d_px"], default["d"] * 20e3)


def test_overlay_draws_each_detection_and_writes_a_video(tmp_path, bed, capsys):
    from bedarmor.imaging.overlay import draw_detections

    frames, truth = rendered(bed, Look.clean())
    raw = detect_all(frames[:2], truth[truth["frame"] <= truth["frame"].min() + 1])
    found = pd.concat([detections_table(part, n, float(n), CAL, None) for n, part in raw.groupby("frame")])
    first = found[found["frame"] == found["frame"].min()]
    picture = draw_detections(frames[0], first)
    assert picture.shape == (*frames[0].shape, 3) and picture.dtype == np.uint8
    red = (picture[..., 0] > 200) & (picture[..., 1] < 80)
    cyan = (picture[..., 2] > 200) & (picture[..., 0] < 80)
    assert red.any() and cyan.any()  # both species drawn in their colours
    row = first[first["species"] == "large"].iloc[0]
    ring = np.hypot(
        *np.mgrid[: picture.shape[0], : picture.shape[1]][::-1]
        - np.array([row.column, row.row])[:, None, None]
    )
    on_ring = np.abs(ring - row.radius) < 1.0
    assert (
        red[on_ring].mean() > 0.3 and red[ring < row.radius - 2].mean() < 0.02
    )  # a ring on the measured edge
    stack = tmp_path / "stack.tif"
    tifffile.imwrite(stack, (frames[:2] * 30000).astype(np.uint16))
    found.assign(frame=found["frame"] - found["frame"].min()).to_parquet(tmp_path / "det.parquet")
    assert (
        main(
            [
                "images",
                "overlay",
                str(stack),
                "--detections",
                str(tmp_path / "det.parquet"),
                "-o",
                str(tmp_path / "ov"),
                "--video",
                "--quiet",
            ]
        )
        == 0
    )
    assert len(list((tmp_path / "ov").glob("overlay-*.png"))) == 2
    assert iio.improps(tmp_path / "ov" / "overlay.mp4", plugin="pyav").shape[0] == 2
    one = tmp_path / "one.tif"  # fewer frames than the detections: the others are named, not drawn
    tifffile.imwrite(one, (frames[0] * 30000).astype(np.uint16))
    argv = ["images", "overlay", str(one), "--detections", str(tmp_path / "det.parquet"), "--quiet"]
    assert main([*argv, "-o", str(tmp_path / "ov1")]) == 0
    assert "1 of the detections' frames lie beyond the 1 frames given" in capsys.readouterr().out


def test_detect_follows_the_grain_sizes_it_is_given(tmp_path, bed):
    """The tiny bed scaled x2 (3 and 6 mm grains) seen at 8 px/mm, not the 20 px/mm the detector was
    tuned on: with --d-small/--d-large the detections meet the goals of the paper's sizes (recall,
    diameters, phi_l of the true species); with the paper's sizes the 48-px large grains lie outside
    the detector's radii and phi_l fails."""
    config, particles = bed
    scale, px_per_mm = 2.0, 8.0
    scaled = particles[particles["frame"] <= 23].copy()
    scaled[["x", "y", "z", "d"]] *= scale
    geometry = type("Cell", (), {"width_y": scale * config.width_y, "length_x": scale * config.length_x})
    calibration = ["--px-per-mm", str(px_per_mm), "--bottom-row", "330"]
    frames = render_with_cli(tmp_path, geometry, scaled, calibration)
    truth = pd.read_parquet(tmp_path / "r" / "truth.parquet")
    truth["frame"] = truth["frame"].rank(method="dense").astype(int) - 1  # as the frame files are numbered
    cal = Calibration(px_per_mm=px_per_mm, bottom_row=330.0)

    def detect(*sizes):
        out = tmp_path / f"det{len(sizes)}.parquet"
        command = ["images", "detect", *frames, "-o", str(out), *calibration, "--quiet", "--workers", "1"]
        assert main(command + ["--times", str(tmp_path / "r" / "times.csv"), *sizes]) == 0
        found = pd.read_parquet(out)
        scores = score.detection_scores(truth, found, (340, 600), cal.px_per_m, 0.25 * 12)[0]
        rms = score.concentration_rms(
            found, truth, cal, (340, 600), 1.5e-3, cut_threshold=found.attrs["species_threshold"]
        )[0]
        return found, scores, rms

    found, scores, rms = detect("--d-small", "3e-3", "--d-large", "6e-3")
    assert json.loads(found.attrs["grain_diameters"]) == [3e-3, 6e-3]
    assert found.attrs["species_threshold"] == pytest.approx(3e-3 + 3 * 0.4 / (px_per_mm * 1e3))
    assert scores["recall"] > 0.99 and scores["precision"] > 0.99
    assert abs(scores["diameter_bias_px"]) < 0.2 and scores["diameter_rms_px"] < 0.5
    assert rms < 0.05
    _, scores, rms = detect()  # the paper's 1.5 and 3 mm
    assert rms > 0.15


def test_shot_noise_does_not_restart_the_background_but_a_change_of_lighting_does(bed):
    """Issue 24: at ~20 photons a count and read noise, steady lighting keeps the block background
    from frame to frame (one detection pass per frame); a 10 % change of the lighting's shape does
    not."""
    from bedarmor.imaging.background import grain_map_and_background

    look = Look(
        gradient=0.3, stripes=0.15, blur=1.6, photons=20.0, read_noise=0.016, contrast=0.45, halo=0.25
    )
    frames, _ = rendered(bed, look)
    grain_px = 2 * settings_for(CAL).r_max
    _, previous, _, _ = grain_map_and_background(np.round(frames[0] * 255), grain_px)
    kept = [grain_map_and_background(np.round(f * 255), grain_px, previous)[2] for f in frames[1:6]]
    assert all(kept)
    columns = np.linspace(0.9, 1.1, frames[1].shape[1])[None, :]  # the lighting tilts by 20 % across
    assert not grain_map_and_background(np.round(frames[1] * 255 * columns), grain_px, previous)[2]


def test_blank_frames_in_a_record_give_no_grains_and_no_warnings(tmp_path, bed):
    """A frame with no light (the laser off) or saturated white holds no grains: the record still reads
    its real frames as it would alone, with no division warnings, and the command counts every frame
    (it said "0 frames" for a blank record, and a black first frame raised ZeroDivisionError)."""
    import warnings

    real = tiff_frames(tmp_path, bed, 1)[0]
    black, white = tmp_path / "black.tif", tmp_path / "white.tif"
    shape = tifffile.imread(real).shape
    tifffile.imwrite(black, np.zeros(shape, np.uint16))
    tifffile.imwrite(white, np.full(shape, 65535, np.uint16))
    alone = detect_record([real], CAL, [0.0], tmp_path / "alone.parquet", workers=1, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mixed = detect_record(
            [black, real, white], CAL, [0.0, 0.1, 0.2], tmp_path / "mixed.parquet", workers=1, progress=False
        )
    assert len(alone) > 100
    assert set(mixed["frame"]) == {1}
    assert len(mixed) == len(alone)
    assert main(["images", "detect", str(black), "--px-per-mm", "20", "-o", str(tmp_path / "b.parquet")]) == 0


def test_velocimetry_of_frames_without_texture_is_one_sentence(tmp_path, capsys):
    """Blank frames give no correlation in any row: one sentence, no CSV of NaNs with exit 0."""
    paths = []
    for k, level in enumerate((0, 255, 0)):
        paths.append(tmp_path / f"f{k}.png")
        iio.imwrite(paths[-1], np.full((120, 200), level, np.uint8))
    out = tmp_path / "v.csv"
    assert main(["images", "velocity", *map(str, paths), "--px-per-mm", "20", "-o", str(out)]) == 2
    assert "could be correlated" in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize(
    "threshold, ok", [("1.38", False), ("4e-4", False), ("1.38e-3", True), ("3e-3", True)]
)
def test_a_species_threshold_in_the_wrong_unit_is_one_sentence(tmp_path, bed, capsys, threshold, ok):
    """--threshold 1.38 (the paper's value typed in mm) put every grain in the small species with exit 0;
    a threshold outside d_s / 3 to d_l is refused, the paper's 1.38e-3 m and d_l itself are kept."""
    frame = tiff_frames(tmp_path, bed, 1)[0]
    argv = ["images", "detect", str(frame), "--px-per-mm", "20", "--threshold", threshold, "--quiet"]
    assert main([*argv, "-o", str(tmp_path / "d.parquet")]) == (0 if ok else 2)
    assert ok or "it is an apparent diameter in metres" in capsys.readouterr().err


def test_render_keeps_a_frame_with_no_grain_in_view_and_refuses_an_empty_view(tmp_path, bed):
    """A frame whose grains all lie outside the view is rendered as fluid, so images and times keep the
    record's length (it was dropped, and times.csv with it); a view that holds no grain at all (a 2 x 3
    px frame) is one sentence (it was numpy's "need at least one array to stack")."""
    from bedarmor.imaging.frames_io import write_rendering

    config, particles = bed
    first = particles[particles["frame"] == particles["frame"].min()]
    away = first.assign(frame=first["frame"] + 1, t=first["t"] + 0.05, x=first["x"] + 1.0)
    out = write_rendering(pd.concat([first, away]), tmp_path / "r", config.width_y / 2, CAL, SHAPE, "clean")
    assert len(list((out / "frames").glob("*.tif"))) == 2
    assert len(pd.read_csv(out / "times.csv")) == 2
    assert set(pd.read_parquet(out / "truth.parquet")["frame"]) == {int(first["frame"].iloc[0])}
    with pytest.raises(InputError, match="no grain the sheet cuts lies inside the 2 x 3 px frame"):
        render(first, config.width_y / 2, CAL, (2, 3), look=Look.clean())


def test_chunks_cover_the_record_in_order_with_sizes_that_differ_by_at_most_one():
    from bedarmor.imaging.pipeline import balanced_chunks

    assert [len(c) for c in balanced_chunks(120, 32)] == [30, 30, 30, 30]
    assert [len(c) for c in balanced_chunks(65, 32)] == [22, 22, 21]
    assert [len(c) for c in balanced_chunks(32, 32)] == [32]
    assert balanced_chunks(0, 32) == []
    for n, chunk in [(1, 32), (97, 10), (200, 7)]:
        parts = balanced_chunks(n, chunk)
        assert np.array_equal(np.concatenate(parts), np.arange(n))
        assert max(map(len, parts)) <= chunk and max(map(len, parts)) - min(map(len, parts)) <= 1
