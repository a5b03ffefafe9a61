"""Lazy frame sources: TIFF stacks, PNG/JPEG/TIFF sequences and video files, with frame times.

A source is opened anew in each worker process (it holds paths, not file handles), and one frame
is read at a time as float32 grey levels (colour frames are averaged over channels).
"""

import logging
from pathlib import Path

import numpy as np

from bedarmor.errors import InputError, brief

VIDEO = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm"}
STACK = {".tif", ".tiff"}
IMAGE = {".png", ".jpg", ".jpeg", ".bmp", ".gif", *STACK}


class FrameSource:
    """Frames from files: one multi-page TIFF, one video, or a sequence of single images (sorted by name)."""

    def __init__(self, paths):
        self.paths = [Path(p) for p in paths]
        if not self.paths:
            raise InputError("no frame files given.")
        missing = [str(p) for p in self.paths if not p.exists()]
        if missing:
            raise InputError(f"frame file {missing[0]!r} does not exist.")
        folders = [str(p) for p in self.paths if p.is_dir()]
        if folders:
            raise InputError(f"frame file {folders[0]!r} is a folder; give the image files in it.")
        other = [str(p) for p in self.paths if p.suffix.lower() not in IMAGE | VIDEO]
        if other:
            raise InputError(
                f"frame file {other[0]!r} is not an image or a video (expected PNG, JPEG, TIFF, or a video "
                "such as MP4)."
            )
        if len(self.paths) == 1 and self.paths[0].suffix.lower() in VIDEO | STACK:
            self.kind = "video" if self.paths[0].suffix.lower() in VIDEO else "stack"
            self._count = self._count_single()
        else:
            self.kind = "sequence"
            self.paths = sorted(self.paths)
            self._count = len(self.paths)

    def _count_single(self):
        path = self.paths[0]
        try:
            if self.kind == "stack":
                return stack_pages(path)
            import imageio.v3 as iio

            return iio.improps(path, plugin="pyav").shape[0]
        except InputError:
            raise
        except ImportError:
            raise InputError("reading video needs PyAV: pip install av") from None
        except Exception as err:  # the readers raise many kinds for a damaged file
            raise InputError(f"frame file {str(path)!r} could not be opened ({brief(err)}).") from None

    def __len__(self):
        return self._count

    def name(self, index):
        """A readable name of frame `index` for messages."""
        return str(self.paths[index]) if self.kind == "sequence" else f"{self.paths[0]} frame {index}"

    def first(self):
        """Frame 0, or one sentence saying why it cannot be read (for what needs the frame size)."""
        return self.read(0)

    def read(self, index):
        """Frame `index`, or one sentence saying why it cannot be read (for a command that needs every
        frame; `images detect` skips such frames and lists them)."""
        try:
            return self[index]
        except Exception as err:  # the readers raise many kinds for a damaged file
            raise InputError(
                f"frame {self.name(index)!r} could not be read as an image ({brief(err)})."
            ) from None

    def __getitem__(self, index):
        """Frame `index` as a 2-D float32 array (raises on an unreadable or truncated frame)."""
        if self.kind == "sequence" and self.paths[index].suffix.lower() in STACK:
            import tifffile

            image = tifffile.imread(self.paths[index], key=0)  # its first page (2x faster than imageio)
        elif self.kind == "sequence":
            import imageio.v3 as iio

            image = iio.imread(self.paths[index])
        elif self.kind == "stack":
            import tifffile

            with tifffile.TiffFile(self.paths[0]) as tiff:
                image = tiff.pages[index].asarray()
        else:
            import imageio.v3 as iio

            image = iio.imread(self.paths[0], index=index, plugin="pyav")
        return grey_frame(image)


def grey_frame(image):
    """A frame's pixels as a 2-D float32 brightness (colour averaged: samples last, or planar first);
    ValueError where they are not one (complex, NaN or infinite, negative, or not 2-D)."""
    image = np.asarray(image)
    if np.iscomplexobj(image):
        raise ValueError("its pixels are complex numbers, not brightness")
    image = image.astype(np.float32)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        image = image[..., :3].mean(axis=2)
    elif image.ndim == 3 and image.shape[0] in (3, 4):  # planar colour
        image = image[:3].mean(axis=0)
    if image.ndim != 2 or image.size == 0:
        raise ValueError(f"frame has shape {image.shape}, not a 2-D image")
    if not np.all(np.isfinite(image)):
        raise ValueError("it holds NaN or infinite pixels")
    if image.min() < 0:
        raise ValueError(f"it holds negative pixels (down to {image.min():.3g}): brightness is never below 0")
    return image


def check_frame_size(shape, grain_px, name="the record"):
    """Refuse, in one sentence, frames (shape: rows, columns) that cannot hold one large grain
    (grain_px: its diameter [px])."""
    smallest = int(np.ceil(grain_px))
    if min(shape) < smallest:
        raise InputError(
            f"the frames of {name} are {shape[1]} x {shape[0]} px, too small to hold one large grain "
            f"({smallest} px across at this scale); check the files or --px-per-mm."
        )


class _Complaints(logging.Handler):
    """The error records a library logs while it reads (tifffile says "invalid page offset" for a
    truncated stack, and goes on with the pages before it)."""

    def __init__(self):
        super().__init__(logging.ERROR)
        self.messages = []

    def emit(self, record):
        self.messages.append(record.getMessage())


def stack_pages(path):
    """The page count of a multi-page TIFF; InputError in one sentence where tifffile found it
    truncated or damaged (before: the pages up to the damage were read, exit 0)."""
    import tifffile

    complaints = _Complaints()
    logger = logging.getLogger("tifffile")
    logger.addHandler(complaints)
    try:
        with tifffile.TiffFile(path) as tiff:
            count = len(tiff.pages)
    finally:
        logger.removeHandler(complaints)
    if complaints.messages:
        raise InputError(
            f"frame file {str(path)!r} is truncated or damaged after {count} page(s) "
            f"(tifffile: {complaints.messages[0][:120]})."
        )
    return count


def frame_times(n_frames, fps=None, times_file=None):
    """Times [s] of n_frames frames: from a frame rate, or a text/CSV file with one time per frame (or a
    column 't')."""
    if times_file is not None:
        import pandas as pd

        try:
            table = pd.read_csv(times_file, header=None, comment="#")
        except (OSError, ValueError) as err:
            raise InputError(f"time file {str(times_file)!r} could not be read ({brief(err)}).") from None
        if isinstance(table.iloc[0, 0], str):
            table = pd.read_csv(times_file, comment="#")
            if "t" not in table:
                raise InputError(f"time file {str(times_file)!r} needs one time per line or a column 't'.")
            values = pd.to_numeric(table["t"], errors="coerce").to_numpy()
        else:
            values = pd.to_numeric(table.iloc[:, 0], errors="coerce").to_numpy()
        if values.size != n_frames or not np.all(np.isfinite(values)) or np.any(np.diff(values) <= 0):
            raise InputError(
                f"time file {str(times_file)!r} must hold {n_frames} increasing times (it holds "
                f"{values.size})."
            )
        return values
    if fps is None or not fps > 0:
        raise InputError("give a positive frame rate (--fps) or a time file (--times).")
    return np.arange(n_frames) / fps
