"""Batch detection over a record: parallel, chunked, resumable; one bad frame never stops the run.

Frames are cut into chunks; each chunk's detections go to WORK/chunk-NNNNNN.parquet (renamed into
place when whole), so a rerun skips finished chunks. Chunks run in local processes, or on a
dask.distributed cluster when a scheduler address is given. Frames that cannot be read are named
at the end and the run fails (FrameErrors), after everything readable is written.
"""

import hashlib
import json
import shutil
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from bedarmor._version import __version__
from bedarmor.errors import InputError, check_grain_diameters
from bedarmor.fileio import write_text_atomic
from bedarmor.imaging.calibration import Calibration
from bedarmor.imaging.classify import check_threshold, classify, default_threshold
from bedarmor.imaging.detect import DetectorSettings, detect_in_record
from bedarmor.imaging.frames import FrameSource, check_frame_size
from bedarmor.physics import D_LARGE, D_SMALL

DIAMETER_ERROR_PX = 0.4  # measured diameter RMS error on rendered frames (docs/imaging.md)


class FrameErrors(InputError):
    """Some frames could not be read; the message lists them, one per line."""


def settings_for(calibration, d_small=D_SMALL, d_large=D_LARGE, min_fraction=0.25, centre_fit=False):
    """Detector radii [px] from the grain sizes: from min_fraction of the small radius to 1.1 x the large;
    centre_fit: see DetectorSettings."""
    return DetectorSettings(
        r_min=max(min_fraction * d_small / 2 * calibration.px_per_m, 2.0),
        r_max=1.1 * d_large / 2 * calibration.px_per_m,
        centre_fit=centre_fit,
    )


DETECTION_COLUMNS = (
    *("frame", "t", "x", "z", "d", "species", "x_px", "y_px", "d_px"),
    *("column", "row", "radius", "rays", "rms"),
)


def detections_table(found, frame, t, calibration, threshold):
    """Pixel detections of one frame as ParticleTable rows: x, z, apparent d [m], species, and the
    image column x_px, row y_px and apparent diameter d_px [px]."""
    column, row, radius = (found[name].to_numpy() for name in ("column", "row", "radius"))
    x, z = calibration.to_metres(column, row)
    d = 2 * radius / calibration.px_per_m
    return pd.DataFrame(
        {
            "frame": np.full(column.size, frame),
            "t": np.full(column.size, t),
            "x": x,
            "z": z,
            "d": d,
            "species": classify(d, threshold),
            "x_px": column,
            "y_px": row,
            "d_px": 2 * radius,
            "column": column,
            "row": row,
            "radius": radius,
            "rays": found["rays"].to_numpy(),
            "rms": found["rms"].to_numpy(),
        }
    )


def record_optics(source, settings):
    """(edge model, block background) of a record, measured on its first frame (detected until its
    background settles, see `detect_in_record`); (None, None) if that frame cannot be read. The edge
    model is None where the frame holds no grain to measure it on; the chunks then measure their own."""
    try:
        image = source[0]
    except Exception:  # the chunk that holds it reports the frame
        return None, None
    _, edge, background = detect_in_record(image, settings)
    return (edge if edge.grains else None), background


def balanced_chunks(n_frames, chunk):
    """Frame indices in ceil(n_frames / chunk) chunks of at most `chunk` frames whose sizes differ by at
    most one (120 frames at 32: four of 30, not 32, 32, 32, 24, so two workers end together)."""
    n_chunks = -(-n_frames // chunk)
    return list(np.array_split(np.arange(n_frames), n_chunks)) if n_frames else []


def process_chunk(paths, indices, times, calibration, settings, threshold, edge=None, background=None):
    """Detect in the frames `indices` of the source; returns (detections DataFrame, [(index, name,
    error)]). `edge` and `background` (the record's, `record_optics`) are the starting edge model and
    block background; without them the chunk measures its own on its first frame with grains. Each
    frame's background estimate starts from the one before."""
    source = FrameSource(paths)
    tables, errors, shape = [], [], None
    for index in indices:
        try:
            image = source[index]
            shape = shape or source.first().shape  # one record, one frame size: z is rows from the bottom
            if image.shape != shape:
                raise ValueError(f"frame is {image.shape[1]} x {image.shape[0]} px, the record's first "
                                 f"{shape[1]} x {shape[0]} px")  # fmt: skip
        except Exception as err:  # readers raise many kinds for damaged or truncated files
            errors.append((int(index), source.name(index), f"{type(err).__name__}: {err}"))
            continue
        found, measured, background = detect_in_record(image, settings, edge, background)
        if measured.grains:  # measured on the first frame that can be, then reused
            edge = measured
        tables.append(detections_table(found, int(index), float(times[index]), calibration, threshold))
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(columns=DETECTION_COLUMNS)
    table.attrs["edge"] = asdict(edge) if edge is not None else None
    return table, errors


def _finished_chunks(work):
    return {int(p.stem.split("-")[1]) for p in work.glob("chunk-*.parquet")}


def _write_chunk(work, number, table, errors):
    """A chunk's files, its Parquet last: the chunk counts as finished only once that is in place."""
    partial = work / f".chunk-{number:06d}.parquet"
    table.to_parquet(partial, index=False)
    write_text_atomic(work / f"chunk-{number:06d}.errors.json", json.dumps(errors))
    write_text_atomic(work / f"chunk-{number:06d}.edge.json", json.dumps(table.attrs.get("edge")))
    partial.rename(work / f"chunk-{number:06d}.parquet")


def chunk_key(source, times, calibration, settings, threshold, chunk, grain_diameters):
    """What a batch's chunks are computed from, as one digest: every frame file (path, size, mtime),
    the frame times, the calibration, detector settings, threshold, chunk size, grain diameters
    and bedarmor's version."""
    files = [
        (str(Path(p).resolve()), Path(p).stat().st_size, Path(p).stat().st_mtime_ns) for p in source.paths
    ]
    inputs = {
        "files": files,
        "frames": len(source),
        "times": np.round(np.asarray(times, float), 9).tolist(),
        "calibration": repr(calibration),
        "settings": repr(settings),
        "threshold": float(threshold),
        "chunk": int(chunk),
        "grain_diameters": list(map(float, grain_diameters)),
        "bedarmor": __version__,
    }
    return hashlib.sha256(json.dumps(inputs, sort_keys=True).encode()).hexdigest()


def keep_matching_chunks(work, key):
    """Reuse the chunks in `work` only if they were computed from the same inputs (key.json); else
    remove them, with a note, and record the new key (atomically)."""
    record = work / "key.json"
    if work.exists() and any(work.iterdir()):
        old = json.loads(record.read_text()).get("key") if record.exists() else None
        if old != key:
            print(
                f"note: {work} held chunks of other frames or settings; they are discarded and redone.",
                file=sys.stderr,
            )
            shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    write_text_atomic(record, json.dumps({"key": key}))


def detect_record(
    frames,
    calibration: Calibration,
    times,
    output,
    *,
    threshold: float | None = None,
    workers: int = 2,
    chunk: int = 32,
    scheduler: str | None = None,
    progress: bool = True,
    d_small: float = D_SMALL,
    d_large: float = D_LARGE,
    centre_fit: bool = False,
) -> pd.DataFrame:
    """Detect and classify the grains in every frame; write the ParticleTable (Parquet) to `output`.

    Parameters
    ----------
    frames : FrameSource or sequence of paths
        The record: a TIFF stack, a video, or image files.
    calibration : Calibration
        Image scale and the row of the channel bottom.
    times : array_like
        Time of each frame [s].
    output : path
        The Parquet file; chunks are kept in OUTPUT.parts/ for resuming and removed when done.
    threshold : float, optional
        Species threshold on apparent diameter [m] (default d_s + 3 x 0.4 px).
    workers, chunk : int
        Local processes and frames per resumable chunk.
    scheduler : str, optional
        A dask.distributed scheduler address instead of local processes.
    progress : bool
        Show a progress bar.
    d_small, d_large : float
        The grains' true diameters [m] (default the paper's 1.5 and 3 mm): the detector's radii,
        the default threshold and the cut correction follow them.
    centre_fit : bool
        Average each centre with a least-squares fit of the grain's edge (`disk_fit`): smaller centre
        errors on noisy, low-contrast frames (e.g. index-matched beds) at about three times the time.

    Returns
    -------
    DataFrame
        The detections: a ParticleTable with column, row [px], mass and the species threshold,
        grain diameters and calibration in attrs.
    """
    check_grain_diameters(d_small, d_large)
    calibration.check(d_small)
    source = frames if isinstance(frames, FrameSource) else FrameSource(frames)
    check_frame_size(source.first().shape, d_large * calibration.px_per_m, str(source.paths[0]))
    settings = settings_for(calibration, d_small, d_large, centre_fit=centre_fit)
    if threshold is None:
        threshold = default_threshold(DIAMETER_ERROR_PX / calibration.px_per_m, d_small)
    check_threshold(threshold, d_small, d_large)
    output = Path(output)
    work = output.with_suffix(".parts")
    key = chunk_key(source, times, calibration, settings, threshold, chunk, (d_small, d_large))
    keep_matching_chunks(work, key)
    chunks = balanced_chunks(len(source), chunk)
    todo = [k for k in range(len(chunks)) if k not in _finished_chunks(work)]
    edge, background = record_optics(source, settings) if todo else (None, None)
    arguments = [
        (list(map(str, source.paths)), chunks[k], times, calibration, settings, threshold, edge, background)
        for k in todo
    ]
    bar = tqdm(
        total=len(source),
        initial=len(source) - sum(len(chunks[k]) for k in todo),
        unit="frame",
        desc="detecting",
        disable=not progress,
        mininterval=1.0,
    )
    for number, (table, errors) in _run_chunks(todo, arguments, workers, scheduler):
        _write_chunk(work, number, table, errors)
        bar.update(len(chunks[number]))
    bar.close()
    return _assemble(work, output, calibration, threshold, len(chunks), (d_small, d_large))


def _run_chunks(numbers, arguments, workers, scheduler):
    """Yield (chunk number, result) as chunks finish: dask cluster, process pool, or in this process."""
    if scheduler:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed

        with Client(scheduler) as client:
            futures = {
                client.submit(process_chunk, *args, pure=False): n for n, args in zip(numbers, arguments)
            }
            for future in dask_completed(futures):
                yield futures[future], future.result()
        return
    if workers <= 1:
        for n, args in zip(numbers, arguments):
            yield n, process_chunk(*args)
        return
    with ProcessPoolExecutor(workers) as pool:
        futures = {pool.submit(process_chunk, *args): n for n, args in zip(numbers, arguments)}
        for future in as_completed(futures):
            yield futures[future], future.result()


def _assemble(work, output, calibration, threshold, n_chunks, grain_diameters):
    tables = [pd.read_parquet(work / f"chunk-{k:06d}.parquet") for k in range(n_chunks)]
    errors = [
        e for k in range(n_chunks) for e in json.loads((work / f"chunk-{k:06d}.errors.json").read_text())
    ]
    edge_files = [work / f"chunk-{k:06d}.edge.json" for k in range(n_chunks)]
    edges = [json.loads(path.read_text()) if path.exists() else None for path in edge_files]
    table = pd.concat(tables, ignore_index=True)
    table.attrs = {
        "source": "images",
        "species_threshold": threshold,
        "grain_diameters": json.dumps(list(grain_diameters)),  # true d_small, d_large [m]
        "calibration": json.dumps(asdict(calibration)),
        "edge_models": json.dumps(edges),  # per chunk: the measured blur, halo and edge offset [px]
    }
    partial = output.with_name(f".{output.name}.partial")
    table.to_parquet(partial, index=False)
    partial.replace(output)  # whole or not at all
    if errors:
        lines = "\n".join(f"  {name}: {message}" for _, name, message in errors)
        raise FrameErrors(
            f"{len(errors)} frame(s) could not be read and were skipped (the rest is in {output}):\n{lines}"
        )
    for path in work.iterdir():
        path.unlink()
    work.rmdir()
    return table


__all__ = ["Calibration", "FrameErrors", "detect_record", "settings_for"]
