"""`bedarmor reproduce`: every stage of the paper's findings, into report.md, report.html and claims.csv.

Stages (each resumable: a finished stage leaves stages/NAME.csv and NAME.json, what it was computed
from; a rerun with the same inputs skips it, one with other inputs is refused unless --fresh):
  continuum  the five Table S1 model runs (claims 1-2, Figs. 2D, 3A-C, S4D)
  dem        the DEM bed at u_top = 0.05 and 0.08 m/s (claims 3-6, Figs. 2A-C, 4B-D)
  images     laser-sheet frames rendered from the DEM bed through the image pipeline (claim 7, S2D)
  field      the field-scale armoring time (claim 8)
Under mpirun only the DEM runs use every rank; rank 0 does the rest.
"""

import html
import shutil
import time
from pathlib import Path

import pandas as pd

from bedarmor import physics
from bedarmor._version import __version__
from bedarmor.continuum.paper import estimates, table_s1
from bedarmor.errors import InputError
from bedarmor.fileio import launcher_rank, launcher_size, write_csv_atomic, write_text_atomic
from bedarmor.report import verdicts
from bedarmor.report.continuum import reproduce_continuum
from bedarmor.report.page import figure_html, table_rows, write_page
from bedarmor.report.runner import StageRunner, digest, first_difference  # noqa: F401
from bedarmor.report.verdicts import claim_row
from bedarmor.settings import to_toml

SCALES = ("tiny", "small", "column", "paper")
STAGES = ("continuum", "dem", "images", "field")
OUTPUTS = (
    "stages",
    "continuum",
    "dem",
    "images",
    "report.md",
    "report.html",
    "claims.csv",
    "settings.toml",
    "continuum_claims.csv",
)  # what --fresh removes (and fig*.png)


def field_scale_claim(scale):
    """Claim 8: t_adv ~ h_bl / (a U_sf) at field scale, against the paper's 1-2 h."""
    low, high = (t / 3600 for t in physics.field_advection_times())
    row = claim_row(
        "8",
        "Arithmetic on the paper's numbers (not a finding of a run): field-scale armoring time "
        "t_adv = h_bl/(a U_sf), h_bl = 3-5 d, d = 1 cm, U_sf = 1 cm/s, a = 1e-3",
        f"{low:.2f}-{high:.2f} h (paper 1-2 h)",
        "1-2 h",
        verdicts.field_scale(low, high),
        scale,
        "the paper's field numbers (Discussion), physics.field_advection_times",
    )
    return pd.DataFrame([row])


def markdown_table(table):
    """A claims DataFrame as a Markdown table."""
    lines = [
        "| # | claim | measured now | paper | verdict | scale and source |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in table.itertuples():
        verdict = row.verdict + (f" ({row.why})" if isinstance(row.why, str) and row.why else "")
        lines.append(f"| {row.id} | {row.claim} | {row.measured} | {row.paper} | {verdict} | {row.source} |")
    return "\n".join(lines)


def stage_inputs(scale):
    """What each stage is computed from: the scale, every setting that feeds it (and its upstream
    stages'), and the package version. A stage whose inputs changed is recomputed, never reused."""
    from bedarmor.report import dem, images
    from bedarmor.report.continuum import n_cells_for

    base = {"bedarmor": __version__, "scale": scale}
    model = {
        **base,
        "paper_estimates": estimates(),
        "table_s1": table_s1().to_dict("list"),
        "n_cells": n_cells_for(scale),
    }
    dem_runs = {**base, "runs": {c.name: dem.stage_config(scale, c).to_dict()["dem"] for c in dem.CASES}}
    return {
        "continuum": model,
        "dem": {**dem_runs, "model": model},  # claim 4 compares with the model runs
        "images": {
            **base,
            "dem": dem_runs,
            "px_per_mm": images.PX_PER_MM,
            "width_px": images.WIDTH_PX,
            "max_frames": max_frames(scale),
        },
        "field": {**base, "times": list(physics.field_advection_times())},
    }


def max_frames(scale):
    """Frames of the DEM run that the image stage renders."""
    return 12 if scale == "tiny" else 48


def mpi_rank():
    """This process's MPI rank from the launcher's environment (0 when not under mpirun)."""
    return launcher_rank()


class Stages(StageRunner):
    """The reproduction's stages (`runner.StageRunner`): a finished stage leaves stages/NAME.csv (its
    claims rows) and NAME.json (what it was computed from, with its hash)."""

    def __init__(self, out_dir):
        super().__init__(
            out_dir, "a reproduction", "rerun with --fresh to start over, or choose another --out"
        )

    def done(self, name, inputs):
        """True if the stage finished from these inputs; raises if it finished from others."""
        return self.finished(name, inputs, (f"stages/{name}.csv",))

    def load(self, name):
        return pd.read_csv(
            self.folder / f"{name}.csv",
            dtype={"id": str, "why": str},
            keep_default_na=False,
            na_values={"holds": [""]},
        )

    def save(self, name, table, inputs):
        write_text_atomic(self.folder / f"{name}.csv", table.to_csv(index=False))
        self.mark(name, inputs)
        return table


def remove_outputs(out_dir, names):
    """Remove the files and folders `names` from out_dir (what a command wrote there), nothing else."""
    out = Path(out_dir)
    for name in names:
        path = out / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()


def clear(out_dir):
    """Remove what a reproduction wrote into out_dir (--fresh), and nothing else."""
    remove_outputs(out_dir, OUTPUTS)
    for figure in Path(out_dir).glob("fig*.png"):
        figure.unlink()


def run_stages(out_dir, scale, progress=True):
    """Run the stages not yet done; returns the claims table in the paper's order (or None on ranks > 0)."""
    from bedarmor.report.dem import FAST, reproduce_dem, run_dem_stage, stage_config
    from bedarmor.report.images import reproduce_images

    out_dir = Path(out_dir)
    under_mpi = launcher_size() > 1
    if mpi_rank() > 0:
        run_dem_stage(out_dir / "dem", scale, progress=False, parallel=False)
        wait_for_rank_zero(out_dir)
        return None
    stages = Stages(out_dir)
    inputs = stage_inputs(scale)
    names = list(STAGES)
    for number, name in enumerate(names, start=1):
        if stages.done(name, inputs[name]):
            print(f"[{number}/{len(names)}] {name}: done before, kept", flush=True)
            continue
        print(f"[{number}/{len(names)}] {name} ...", flush=True)
        started = time.perf_counter()
        if name == "continuum":
            table = reproduce_continuum(out_dir, scale, progress=progress)
        elif name == "dem":
            table, _ = reproduce_dem(out_dir, scale, progress=progress, parallel=not under_mpi)
        elif name == "images":
            table, _ = reproduce_images(
                out_dir,
                out_dir / "dem" / FAST.name,
                stage_config(scale, FAST),
                max_frames=max_frames(scale),
                progress=progress,
                scale=scale,
            )
        else:
            table = field_scale_claim(scale)
        stages.save(name, table, inputs[name])
        print(f"[{number}/{len(names)}] {name}: {time.perf_counter() - started:.0f} s", flush=True)
    return pd.concat([stages.load(name) for name in names], ignore_index=True)


def used_settings(scale):
    """Every setting of the reproduction: the model estimates, both DEM runs, the image rendering."""
    from bedarmor.report import dem, images

    dt = dem.stage_config(scale, dem.FAST).timestep
    return {
        "scale": scale,
        "paper_estimates": estimates(),
        "dem": {
            f"u_top_{round(case.u_top * 100)}cm_per_s": dem.stage_config(scale, case).to_dict()["dem"]
            for case in dem.CASES
        },
        "dem_timestep": {"dt": dt, "status": dem.TIMESTEP_STATUS.get(dt, "not studied")},
        "stage_hashes": {name: digest(inputs) for name, inputs in stage_inputs(scale).items()},
        "images": {
            "px_per_mm": images.PX_PER_MM,
            "width_px": images.WIDTH_PX,
            "look": "realistic",
            "sheet": "mid-width of the cell",
            "source_run": f"dem/{dem.FAST.name}",
        },
    }


FINISHED = ".reproduce-finished"


def wait_for_rank_zero(out_dir, poll=2.0):
    """Ranks > 0 stay alive until rank 0 has finished (MPICH ends the whole job once one rank exits)."""
    marker = Path(out_dir) / FINISHED
    while not marker.exists():
        time.sleep(poll)


def figure_list(out_dir):
    return sorted(p.name for p in Path(out_dir).glob("fig*.png"))


def sensitivity_table(out_dir):
    """The creep-diffusivity sensitivity of claims 1b and 2 (continuum/creep_sensitivity.csv), or None."""
    path = Path(out_dir) / "continuum" / "creep_sensitivity.csv"
    if not path.exists():
        return None
    table = pd.read_csv(path)
    table["note"] = table["note"].fillna("")
    return table.round(
        {
            "z_c_hat": 3,
            "t_adv": 0,
            "rapid_rate_ds_per_h": 2,
            "slow_rate_ds_per_h": 4,
            "crossing_t_over_t_adv": 2,
        }
    )


def sensitivity_markdown(out_dir):
    """Markdown lines of the sensitivity table (none without it)."""
    table = sensitivity_table(out_dir)
    if table is None:
        return []
    header = "| " + " | ".join(table.columns) + " |"
    lines = [header, "| " + " | ".join("---" for _ in table.columns) + " |"]
    lines += [
        "| " + " | ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in row) + " |"
        for row in table.values
    ]
    return [
        "## Model consistency: sensitivity to the estimated creep diffusivity",
        "",
        "Claims 1b and 2 follow from one estimated D_creep that sets z_c, q and t_adv of all five runs. "
        "The same runs with D_creep x 0.1, 1 and 10:",
        "",
        *lines,
        "",
    ]


def write_markdown(out_dir, table, scale, elapsed):
    lines = [
        "# bedarmor reproduction report",
        "",
        f"bedarmor {__version__}, scale `{scale}`, {elapsed:.0f} s in this call (finished stages are kept). "
        "Every verdict is computed from this "
        "run's numbers "
        "with the tolerances stated in `bedarmor/report/` (continuum.py, dem.py, images.py, reproduce.py).",
        "",
        markdown_table(table),
        "",
        *sensitivity_markdown(out_dir),
        "## Figures",
        "",
        *[f"![{name}]({name})" for name in figure_list(out_dir)],
        "",
        "Numbers behind the figures: `continuum/` (model phi_l(t, z) NetCDF, armor CSV, runs.csv), "
        "`dem/u_top_*/` (particles/ Parquet, phi_l.nc, armor.csv, measurements.json, thermo.csv; "
        "kinematics/ with com.csv, profiles.csv, msd.nc and the velocity and MSD fits), "
        "`images/` (rendered frames, truth.parquet, detections.parquet, phi_l_images.nc, u_x_images.csv); "
        "settings in `settings.toml`.",
        "",
    ]
    (Path(out_dir) / "report.md").write_text("\n".join(lines))


def write_html(out_dir, table, scale, elapsed):
    """report.html: one self-contained page (`report.page.write_page`, figures embedded)."""
    kind = {"yes": "holds", "NO": "fails", "not judged": "unjudged"}
    rows = table_rows(
        [
            (row.id, row.claim, row.measured, row.paper, row.source, verdict_text(row))
            for row in table.itertuples()
        ],
        [kind[row.verdict] for row in table.itertuples()],
    )
    sensitivity = sensitivity_table(out_dir)
    sensitivity_html = (
        "<h2>Model consistency: sensitivity to the estimated creep diffusivity</h2>"
        "<p>Claims 1b and 2 follow from one estimated D_creep; the same runs with D_creep x 0.1, 1, 10:</p>"
        + sensitivity.to_html(index=False, border=0)
        if sensitivity is not None
        else ""
    )
    figures = "\n".join(figure_html(Path(out_dir) / name, name) for name in figure_list(out_dir))
    body = f"""<h1>bedarmor reproduction report</h1>
<p>bedarmor {__version__}, scale <code>{html.escape(scale)}</code>, {elapsed:.0f} s in this call
(finished stages are kept).
Every verdict is computed from this run's numbers.</p>
<table id="claims"><thead>
<tr><th>#</th><th>claim</th><th>measured now</th><th>paper</th><th>scale and source</th><th>verdict</th></tr>
</thead>
<tbody>
{rows}
</tbody></table>
{sensitivity_html}
<h2>Figures</h2>
{figures}"""
    write_page(Path(out_dir) / "report.html", "bedarmor reproduction report", body)


def verdict_text(row):
    """A claim's verdict with its reason, as the report shows it."""
    return row.verdict + (f" ({row.why})" if isinstance(row.why, str) and row.why else "")


def reproduce(
    out_dir, *, scale: str = "small", progress: bool = True, fresh: bool = False
) -> pd.DataFrame | None:
    """Reproduce the paper's findings: every stage into out_dir, then report.html, report.md, claims.csv.

    Parameters
    ----------
    out_dir : path
        Output folder; finished stages in it are kept (resumable).
    scale : {"tiny", "small", "column", "paper"}
        Sizes of the runs (README: what each scale can judge).
    progress : bool
        Show progress bars.
    fresh : bool
        First remove what an earlier reproduction wrote into out_dir (a rerun with other inputs
        is refused without it).

    Returns
    -------
    DataFrame or None
        The claims table (None on MPI ranks > 0).
    """
    if scale not in SCALES:
        raise InputError(f"unknown scale {scale!r}; choose one of {', '.join(SCALES)}.")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out {str(out_dir)!r} is a file, not a folder.")
    if fresh and mpi_rank() == 0:
        clear(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if mpi_rank() == 0:
        (out_dir / FINISHED).unlink(missing_ok=True)
    try:
        table = run_stages(out_dir, scale, progress)
    finally:
        if mpi_rank() == 0:
            (out_dir / FINISHED).touch()  # releases the other ranks, also when a stage failed
    if table is None:
        return None
    elapsed = time.perf_counter() - start
    (out_dir / "settings.toml").write_text(to_toml(used_settings(scale)))
    write_markdown(out_dir, table, scale, elapsed)
    write_html(out_dir, table, scale, elapsed)
    write_csv_atomic(table, out_dir / "claims.csv", index=False)
    return table
