"""The image part of the reproduction: laser-sheet frames rendered from the DEM bed go through the
whole pipeline, and what it measures is compared with the DEM's own numbers (claim 7, Fig. S2D)."""

from pathlib import Path

import imageio.v3 as iio
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from bedarmor.dem.run import read_frames
from bedarmor.imaging import classify as cl
from bedarmor.imaging import motion, score
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.frames_io import write_rendering
from bedarmor.imaging.overlay import draw_detections
from bedarmor.imaging.pipeline import detect_record
from bedarmor.report import verdicts
from bedarmor.report.verdicts import claim_row

PX_PER_MM = 20.0
WIDTH_PX = 1200
PHI_TOLERANCE = 0.05  # RMS of phi_l(z, t) against the DEM's own sheet
VELOCITY_TOLERANCE = 0.10  # median relative error of u_x(z) in the rows moving faster than 0.1 x max


def figure_sizes(found, truth, matches, path):
    """Fig. S2D analogue: apparent diameters of the detections by true species, with both thresholds."""
    species = pd.Series(truth.loc[matches["truth"], "species"].to_numpy(), index=matches["found"].to_numpy())
    d = found.loc[species.index, "d"] * 1e3
    fig, ax = plt.subplots(figsize=(5.5, 3.6), constrained_layout=True)
    bins = np.linspace(0, 3.2, 65)
    for name, colour in (("small", "C0"), ("large", "C3")):
        ax.hist(d[(species == name).to_numpy()], bins, color=colour, alpha=0.6, label=f"true {name}")
    ax.axvline(cl.PAPER_THRESHOLD * 1e3, color="k", ls=":", label="paper 1.38 mm")
    ax.axvline(
        found.attrs.get("species_threshold", np.nan) * 1e3, color="k", ls="--", label="default threshold"
    )
    ax.set(xlabel="apparent diameter [mm]", ylabel="detections")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def reproduce_images(out_dir, dem_folder, config, max_frames=48, progress=True, scale="small"):
    """Render the DEM run at u_top = 0.08 m/s, run the pipeline, compare; returns (claims table, numbers)."""
    out = Path(out_dir) / "images"
    frames = read_frames(dem_folder)
    bed = frames[~frames["driven"] & (frames["frame"] < max_frames)]
    rows = int(np.ceil((bed["z"].max() + config.d_large) * PX_PER_MM * 1e3)) + 10
    calibration = Calibration(PX_PER_MM, bottom_row=rows - 5.0)
    shape = (rows, WIDTH_PX)
    if not (out / "truth.parquet").exists():
        write_rendering(
            bed, out, config.width_y / 2, calibration, shape, "realistic", x_period=config.length_x
        )
    truth = pd.read_parquet(out / "truth.parquet")
    times = pd.read_csv(out / "times.csv")["t"].to_numpy()
    paths = sorted((out / "frames").glob("*.tif"))
    found = (
        pd.read_parquet(out / "detections.parquet")
        if (out / "detections.parquet").exists()
        else detect_record(paths, calibration, times, out / "detections.parquet", progress=progress)
    )
    phi_rms, field = score.concentration_rms(
        found, truth, calibration, shape, config.d_small / 2, cut_threshold=found.attrs["species_threshold"]
    )
    field.to_netcdf(out / "phi_l_images.nc")
    interval = float(np.median(np.diff(times)))
    binary = (motion.binary_image(found[found["frame"] == n], shape) for n in sorted(found["frame"].unique()))
    profile = motion.velocity_profile(binary, interval, calibration)
    profile.to_csv(out / "u_x_images.csv")
    u_median, u_p90 = score.velocity_errors(
        profile, score.true_row_velocity(truth, interval, shape, calibration.px_per_m)
    )
    scores, matches, _ = score.detection_scores(truth, found, shape, calibration.px_per_m, 4.0)
    figure_sizes(found, truth, matches, Path(out_dir) / "figS2D_apparent_diameters.png")
    first = int(found["frame"].min())
    iio.imwrite(
        Path(out_dir) / "figS2B_detections_overlay.png",
        draw_detections(iio.imread(paths[first]), found[found["frame"] == first]),
    )
    numbers = {
        "phi_rms": phi_rms,
        "u_median_error": u_median,
        "u_p90_error": u_p90,
        **scores,
        "frames": len(paths),
    }
    row = claim_row(
        "7",
        "Image pipeline on laser-sheet frames rendered from the DEM bed recovers its phi_l(z, t) and u_x(z)",
        f"phi_l RMS {phi_rms:.3f}; u_x median error {100 * u_median:.1f} % (90th pct {100 * u_p90:.0f} %); "
        f"recall {scores['recall']:.3f}, precision {scores['precision']:.3f}, centre RMS "
        f"{scores['centre_rms_px']:.2f} px",
        "agreement of image and tracking profiles (SI 4)",
        verdicts.images_recover(phi_rms, u_median, PHI_TOLERANCE, VELOCITY_TOLERANCE),
        scale,
        f"images: {len(paths)} frames rendered ({PX_PER_MM:g} px/mm, realistic look) from the DEM run "
        f"{Path(dem_folder).name}",
    )
    claim = pd.DataFrame([row])
    return claim, numbers
