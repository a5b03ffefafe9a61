"""Several DEM runs at once: local processes (one per run), or one after another on all MPI ranks."""

import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from tqdm.auto import tqdm

from bedarmor.dem.run import check_same_config, run_dem


def _run_one(job):
    config, out, progress, deadline, stop_time = job
    resume = (Path(out) / "state.json").exists()
    run_dem(config, out, resume=resume, progress=progress, deadline=deadline, stop_time=stop_time)
    return str(out)


def finished(out):
    """Whether the run in folder out has ended (it writes performance.json last)."""
    return (Path(out) / "performance.json").exists()


def run_many(runs, progress=True, parallel=True, deadline=None, stop_times=None):
    """Run (or resume) each (config, folder) not yet finished; in parallel processes unless told not to;
    each stops at its first restart after `deadline` (wall-clock `time.time()` s) where given (one
    after another, a run not begun by then is left for the next call), and at its restart at or
    after its entry of `stop_times` (time of shear [s], None: no stop). Returns {folder: wall time
    [s] it ran in this call} of the runs that ran."""
    for config, out in runs:
        check_same_config(out, config)
    stops = stop_times or [None] * len(runs)
    todo = [
        (config, Path(out), progress and not parallel, deadline, stop)
        for (config, out), stop in zip(runs, stops)
        if not finished(out)
    ]
    walls = {}
    if parallel and len(todo) > 1:
        started = time.time()
        with ProcessPoolExecutor(len(todo)) as pool:
            running = [pool.submit(_run_one, job) for job in todo]
            watch_frames(todo, running, progress)
        walls = {job[1]: time.time() - started for job in todo}  # side by side: each had all of it
    else:
        for k, job in enumerate(todo):
            if k and deadline is not None and time.time() >= deadline:
                break  # one after another: a run not begun by the deadline waits for the next leg
            started = time.time()
            _run_one(job)
            walls[job[1]] = time.time() - started
    return walls


def watch_frames(jobs, running, progress):
    """A progress bar over the frames the parallel runs have written, until they finish (errors re-raised)."""
    total = sum(int(round(config.shear_time / config.output_interval)) + 1 for config, *_ in jobs)
    with tqdm(total=total, unit="frame", desc="DEM runs", disable=not progress, mininterval=2.0) as bar:
        while not all(future.done() for future in running):
            written = sum(
                len(list((out / "particles").glob("frame-*.parquet")))
                for _, out, *_ in jobs
                if (out / "particles").exists()
            )
            bar.update(written - bar.n)
            bar.set_postfix_str("inserting and settling" if written == 0 else "shearing")
            time.sleep(2.0)
        bar.update(total - bar.n)
    for future in running:
        future.result()
