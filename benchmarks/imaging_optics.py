"""Detection on the optics of a real index-matched bed (issue 34 part 7) beside the project's own looks.

    python benchmarks/imaging_optics.py [--frames 10 13 ... 30] [--image docs/imaging_index_matched.png]

Ten frames of the `tiny` DEM bed (about 2,400 grains a look: on three, one or two bad fits moved the
diameter RMS by 0.06-0.12 px) (pair granular, run once and cached under benchmarks/_state/)
rendered at 20 px/mm into 340 x 1200 frames with the clean, hard, noisy and index-matched looks
(`Look.index_matched`, with the paper's sheet of d_s / 10 so that polar cuts are faint; and without
the sheet, to separate the partial cuts from the rest; with and without `--centre-fit`), detected
frame by frame on one process (every frame as a record's first: its background estimated afresh) and
scored against the renderer's truth: F1, small-grain centre RMS beside its Cramer-Rao bound
(`score.centre_crb`: one isolated disk, fluid level known, no stripes or gradient: a lower bound),
diameter bias and RMS, frames per second of `detect_frame`. The issue's targets on such a look:
F1 >= 0.98, small-grain centre RMS <= 0.35 px, diameter RMS <= 0.5 px; on the clean look <= 0.1 px.
"""

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

from bedarmor.dem.run import read_frames, run_dem
from bedarmor.dem.settings import dem_config
from bedarmor.imaging import classify as cl
from bedarmor.imaging import score
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.detect import detect_frame
from bedarmor.imaging.pipeline import detections_table, settings_for
from bedarmor.imaging.render import SHEET_INDEX_MATCHED, Look, render

CAL = Calibration(px_per_mm=20.0, bottom_row=330.0)
SHAPE = (340, 1200)
STATE = Path(__file__).resolve().parent / "_state" / "imaging-optics-tiny"
LOOKS = {  # name: (look, sheet thickness [m], centre_fit)
    "clean": (Look.clean(), 0.0, False),
    "hard": (Look.hard(), 0.0, False),
    "noisy": (Look.noisy(), 0.0, False),
    "index-matched": (Look.index_matched(), SHEET_INDEX_MATCHED, False),
    "index-matched, thin sheet": (Look.index_matched(), 0.0, False),
    "clean, centre fit": (Look.clean(), 0.0, True),
    "index-matched, centre fit": (Look.index_matched(), SHEET_INDEX_MATCHED, True),
    "index-matched, thin, fit": (Look.index_matched(), 0.0, True),
}


def bed(frames):
    """(config, bed grains of the chosen frames) of the tiny DEM run, sheared once and cached."""
    config = dem_config({"contact_engine": "granular"}, preset_name="tiny")
    if not (STATE / "state.json").exists():
        run_dem(config, STATE, progress=False)
    table = read_frames(STATE)
    return config, table[~table["driven"] & table["frame"].isin(frames)]


def scores_of(config, particles, look, thickness, centre_fit=False):
    """(scores, Cramer-Rao bound [px], frames/s, first image) of one look."""
    images, truth = render(
        particles, config.width_y / 2, CAL, SHAPE, look=look, thickness=thickness, x_period=config.length_x
    )
    settings, threshold = settings_for(CAL, centre_fit=centre_fit), cl.default_threshold(0.4 / CAL.px_per_m)
    started, tables = time.perf_counter(), []
    for number, image in zip(sorted(truth["frame"].unique()), images):
        tables.append(
            detections_table(detect_frame(image, settings), int(number), float(number), CAL, threshold)
        )
    rate = len(images) / (time.perf_counter() - started)
    found = pd.concat(tables, ignore_index=True)
    scores, _, _ = score.detection_scores(truth, found, SHAPE, CAL.px_per_m, 4.0)
    small = truth[(truth["species"] == "small") & (0.5 * truth["d"] * CAL.px_per_m >= 4.0)]
    bound = score.centre_crb(look, float(np.median(0.5 * small["d"] * CAL.px_per_m)))
    return scores, bound, rate, images[0]


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--frames",
        type=int,
        nargs="+",
        default=[10, 13, 16, 19, 20, 22, 24, 26, 28, 30],
        help="frames of the tiny run",
    )
    parser.add_argument("--image", type=Path, help="write the index-matched look's first frame (PNG) here")
    args = parser.parse_args()
    config, particles = bed(args.frames)
    for name, (look, thickness, centre_fit) in LOOKS.items():
        s, bound, rate, image = scores_of(config, particles, look, thickness, centre_fit)
        print(
            f"{name:26s} grains {s['n_truth']}  F1 {s['f1']:.4f} (recall {s['recall']:.4f}, precision "
            f"{s['precision']:.4f})  small-grain centre RMS {s['small_centre_rms_px']:.3f} px "
            f"(bound {bound:.3f})  diameter bias {s['diameter_bias_px']:+.3f}, RMS "
            f"{s['diameter_rms_px']:.3f} px  {rate:.1f} frames/s",
            flush=True,
        )
        if args.image and name == "index-matched":
            import imageio.v3 as iio

            iio.imwrite(args.image, (np.clip(image[:, :600], 0, 1.6) / 1.6 * 255).astype(np.uint8))


if __name__ == "__main__":
    main()
