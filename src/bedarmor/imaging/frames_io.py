"""Writing rendered laser-sheet records: 16-bit TIFF frames, ground truth, times and calibration."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import tifffile

from bedarmor.imaging.render import SHEET_INDEX_MATCHED, Look, render

FULL_SCALE = 30000  # fluid brightness 1 is written as this 16-bit grey level


def write_rendering(
    particles, out_dir, y0, calibration, shape, look="realistic", thickness=None, x_period=None, seed=0
):
    """Render every frame of a 3-D ParticleTable into out_dir: frames/frame-NNNNNN.tif (16-bit, uncompressed:
    fast to read), truth.parquet, times.csv. look: a preset's name or a Look; thickness [m]: the
    sheet's (default: the paper's d/10 for a look with partial cuts, else 0)."""
    out = Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    presets = {
        "clean": Look.clean,
        "realistic": Look.realistic,
        "hard": Look.hard,
        "noisy": Look.noisy,
        "index-matched": Look.index_matched,
    }
    style = presets[look]() if isinstance(look, str) else look
    if thickness is None:  # the paper's sheet where the look draws partial cuts, else a plane
        thickness = SHEET_INDEX_MATCHED if style.partial_cuts else 0.0
    frames, truth = render(
        particles, y0, calibration, shape, look=style, thickness=thickness, x_period=x_period, seed=seed
    )
    frame_times = truth.attrs.pop("frame_times")  # every image's, frames with no grain in view too
    for number, image in zip(frame_times, frames):
        tifffile.imwrite(
            out / "frames" / f"frame-{number:06d}.tif",
            np.clip(image * FULL_SCALE, 0, 65535).astype(np.uint16),
        )
    truth.to_parquet(out / "truth.parquet", index=False)
    pd.DataFrame({"t": list(frame_times.values())}).to_csv(out / "times.csv", index=False)
    (out / "calibration.json").write_text(
        json.dumps(
            {
                **calibration.as_dict(),
                "y0": y0,
                "shape": list(shape),
                "look": look if isinstance(look, str) else "custom",
            }
        )
    )
    return out
