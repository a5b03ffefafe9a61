"""Something to look at: every detection drawn on its frame (issue 12, part 4).

Each grain is a circle of its measured radius, red for large and cyan for small, with its track id
when the table has one. Frames are written as PNG, and optionally as one MP4 (PyAV, H.264).
"""

from pathlib import Path

import imageio.v3 as iio
import numpy as np
from PIL import Image, ImageDraw
from tqdm.auto import tqdm

from bedarmor.errors import InputError

COLOURS = {"large": (230, 40, 40), "small": (40, 200, 230)}


def to_rgb(image):
    """An 8-bit RGB view of a grey frame, its brightness stretched between the 1st and 99th percentiles."""
    image = np.asarray(image, float)
    low, high = np.percentile(image, [1, 99])
    grey = np.clip((image - low) / max(high - low, 1e-12), 0, 1) * 255
    return np.repeat(grey.astype(np.uint8)[..., None], 3, axis=2)


def draw_detections(image, detections):
    """RGB uint8 array: the frame with each detection's circle (x_px, y_px, d_px) and track id."""
    canvas = Image.fromarray(to_rgb(image))
    pen = ImageDraw.Draw(canvas)
    columns = ("x_px", "y_px", "d_px") if "x_px" in detections else ("column", "row", "radius")
    for row in detections.itertuples():
        x, y, size = (getattr(row, c) for c in columns)
        radius = size / 2 if columns[2] == "d_px" else size
        colour = COLOURS.get(str(row.species), (255, 255, 0))
        pen.ellipse([x - radius, y - radius, x + radius, y + radius], outline=colour, width=1)
        if "particle" in detections:
            pen.text((x + radius * 0.7, y - radius), str(int(row.particle)), fill=colour)
    return np.asarray(canvas)


def write_overlays(source, detections, out_dir, video=False, fps=24.0, progress=True):
    """Write overlay-NNNNNN.png for every frame of `source` (a FrameSource) that has detections,
    and overlay.mp4 with `video`; returns the list of written files."""
    missing = [c for c in ("frame", "species") if c not in detections]
    if missing or not (
        {"x_px", "y_px", "d_px"} <= set(detections) or {"column", "row", "radius"} <= set(detections)
    ):
        raise InputError(
            "the detections need frame, species and pixel columns x_px, y_px, d_px (the output of "
            "`images detect`)."
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = sorted(int(f) for f in detections["frame"].unique() if 0 <= f < len(source))
    if not frames:
        raise InputError(f"none of the detections' frames lies among the {len(source)} frames given.")
    written, images = [], []
    for frame in tqdm(frames, desc="overlays", unit="frame", disable=not progress):
        picture = draw_detections(source.read(frame), detections[detections["frame"] == frame])
        path = out / f"overlay-{frame:06d}.png"
        iio.imwrite(path, picture)
        written.append(path)
        if video:
            images.append(
                picture[: picture.shape[0] // 2 * 2, : picture.shape[1] // 2 * 2]
            )  # even sides for H.264
    if video:
        path = out / "overlay.mp4"
        iio.imwrite(path, np.stack(images), plugin="pyav", codec="libx264", fps=fps)
        written.append(path)
    return written
