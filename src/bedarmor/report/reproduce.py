"""`bedarmor reproduce`: every stage of the paper's findings, into report.md, report.html and claims.csv.

Stages (each resumable: a finished stage leaves stages/NAME.csv and is skipped on a rerun):
  continuum  the five Table S1 model runs (claims 1-2, Figs. 2D, 3A-C, S4D)
  dem        the DEM bed at u_top = 0.05 and 0.08 m/s (claims 3-6, Figs. 2A-C, 4B-D)
  images     laser-sheet frames rendered from the DEM bed through the image pipeline (claim 7, S2D)
  field      the field-scale armoring time (claim 8)
Under mpirun only the DEM runs use every rank; rank 0 does the rest.
"""

import base64
import html
import os
import time
from pathlib import Path

import pandas as pd

from bedarmor import physics
from bedarmor._version import __version__
from bedarmor.continuum.paper import estimates
from bedarmor.report.continuum import reproduce_continuum
from bedarmor.settings import to_toml

FIELD_RANGE_HOURS = (1.0, 2.0)  # the paper's field-scale t_adv
SCALES = ("tiny", "small", "paper")


def field_scale_claim():
    """Claim 8: t_adv ~ h_bl / (a U_sf) at field scale, against the paper's 1-2 h."""
    low, high = (t / 3600 for t in physics.field_advection_times())
    overlaps = low <= FIELD_RANGE_HOURS[1] and high >= FIELD_RANGE_HOURS[0]
    return pd.DataFrame(
        [
            dict(
                id="8",
                claim="Field-scale armoring time t_adv = h_bl/(a U_sf), h_bl = 3-5 d, d = 1 cm, U_sf = 1 "
                "cm/s, a = 1e-3",
                measured=f"{low:.2f}-{high:.2f} h",
                paper="1-2 h",
                holds=bool(overlaps),
            )
        ]
    )


def markdown_table(table):
    """A claims DataFrame as a Markdown table."""
    lines = ["| # | claim | measured now | paper | holds |", "| --- | --- | --- | --- | --- |"]
    for row in table.itertuples():
        lines.append(
            f"| {row.id} | {row.claim} | {row.measured} | {row.paper} | {'yes' if row.holds else 'NO'} |"
        )
    return "\n".join(lines)


def mpi_rank():
    """This process's MPI rank from the launcher's environment (0 when not under mpirun)."""
    for name in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK"):
        if name in os.environ:
            return int(os.environ[name])
    return 0


class Stages:
    """Finished stages are remembered as stages/NAME.csv (their claims rows)."""

    def __init__(self, out_dir):
        self.folder = Path(out_dir) / "stages"
        self.folder.mkdir(parents=True, exist_ok=True)

    def done(self, name):
        return (self.folder / f"{name}.csv").exists()

    def load(self, name):
        return pd.read_csv(self.folder / f"{name}.csv")

    def save(self, name, table):
        table.to_csv(self.folder / f"{name}.csv", index=False)
        return table


def run_stages(out_dir, scale, progress=True):
    """Run the stages not yet done; returns the claims table in the paper's order (or None on ranks > 0)."""
    from bedarmor.report.dem import FAST, reproduce_dem, run_dem_stage, stage_config
    from bedarmor.report.images import reproduce_images

    out_dir = Path(out_dir)
    under_mpi = int(os.environ.get("PMI_SIZE", os.environ.get("OMPI_COMM_WORLD_SIZE", "1"))) > 1
    if mpi_rank() > 0:
        run_dem_stage(out_dir / "dem", scale, progress=False, parallel=False)
        wait_for_rank_zero(out_dir)
        return None
    stages = Stages(out_dir)
    names = ["continuum", "dem", "images", "field"]
    for number, name in enumerate(names, start=1):
        if stages.done(name):
            print(f"[{number}/{len(names)}] {name}: done before, kept", flush=True)
            continue
        print(f"[{number}/{len(names)}] {name} ...", flush=True)
        started = time.perf_counter()
        if name == "continuum":
            table = reproduce_continuum(out_dir, "small" if scale == "tiny" else scale)
        elif name == "dem":
            table, _ = reproduce_dem(
                out_dir, scale, out_dir / "continuum", progress=progress, parallel=not under_mpi
            )
        elif name == "images":
            table, _ = reproduce_images(
                out_dir,
                out_dir / "dem" / FAST.name,
                stage_config(scale, FAST),
                max_frames=12 if scale == "tiny" else 48,
                progress=progress,
            )
        else:
            table = field_scale_claim()
        stages.save(name, table)
        print(f"[{number}/{len(names)}] {name}: {time.perf_counter() - started:.0f} s", flush=True)
    return pd.concat([stages.load(name) for name in names], ignore_index=True)


def used_settings(scale):
    """Every setting of the reproduction: the model estimates, both DEM runs, the image rendering."""
    from bedarmor.report import dem, images

    return {
        "scale": scale,
        "paper_estimates": estimates(),
        "dem": {
            f"u_top_{round(case.u_top * 100)}cm_per_s": dem.stage_config(scale, case).to_dict()["dem"]
            for case in dem.CASES
        },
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


def write_markdown(out_dir, table, scale, elapsed):
    lines = [
        "# bedarmor reproduction report",
        "",
        f"bedarmor {__version__}, scale `{scale}`, {elapsed:.0f} s. Every verdict is computed from this "
        "run's numbers "
        "with the tolerances stated in `bedarmor/report/` (continuum.py, dem.py, images.py, reproduce.py).",
        "",
        markdown_table(table),
        "",
        "## Figures",
        "",
        *[f"![{name}]({name})" for name in figure_list(out_dir)],
        "",
        "Numbers behind the figures: `continuum/` (model phi_l(t, z) NetCDF, armor CSV, runs.csv), "
        "`dem/u_top_*/` (particles/ Parquet, phi_l.nc, armor.csv, com.csv, profiles.csv, msd.nc, "
        "measurements.json, thermo.csv), "
        "`images/` (rendered frames, truth.parquet, detections.parquet, phi_l_images.nc, u_x_images.csv); "
        "settings in `settings.toml`.",
        "",
    ]
    (Path(out_dir) / "report.md").write_text("\n".join(lines))


def write_html(out_dir, table, scale, elapsed):
    """report.html: one self-contained page (figures embedded as base64 PNG)."""

    def cells(row):
        values = (row.id, row.claim, row.measured, row.paper, "yes" if row.holds else "NO")
        return "".join(f"<td>{html.escape(str(value))}</td>" for value in values)

    rows = "\n".join(
        f"<tr class='{'holds' if row.holds else 'fails'}'>{cells(row)}</tr>" for row in table.itertuples()
    )
    figures = "\n".join(
        f"<figure><img alt='{name}' "
        f"src='data:image/png;base64,{base64.b64encode((Path(out_dir) / name).read_bytes()).decode()}'>"
        f"<figcaption>{html.escape(name)}</figcaption></figure>"
        for name in figure_list(out_dir)
    )
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>bedarmor reproduction report</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 1200px; }}
table {{ border-collapse: collapse; }}
td, th {{ border: 1px solid #999; padding: 4px 8px; vertical-align: top; }}
tr.holds td:last-child {{ background: #d8f0d8; }} tr.fails td:last-child {{ background: #f4d0d0; }}
figure {{ display: inline-block; margin: 1em; }} img {{ max-width: 560px; }}
</style></head>
<body>
<h1>bedarmor reproduction report</h1>
<p>bedarmor {__version__}, scale <code>{scale}</code>, {elapsed:.0f} s.
Every verdict is computed from this run's numbers.</p>
<table id="claims"><thead>
<tr><th>#</th><th>claim</th><th>measured now</th><th>paper</th><th>holds</th></tr>
</thead>
<tbody>
{rows}
</tbody></table>
<h2>Figures</h2>
{figures}
<script>
window.addEventListener("load", function () {{
  var images = Array.prototype.slice.call(document.images);
  document.body.setAttribute("data-figures", images.length);
  var rendered = images.filter(function (i) {{ return i.complete && i.naturalWidth > 0; }});
  document.body.setAttribute("data-figures-rendered", rendered.length);
}});
</script>
</body></html>
"""
    (Path(out_dir) / "report.html").write_text(page)


def reproduce(out_dir, scale: str = "small", progress: bool = True) -> pd.DataFrame | None:
    """Reproduce the paper's findings: every stage into out_dir, then report.html, report.md, claims.csv.

    Parameters
    ----------
    out_dir : path
        Output folder; finished stages in it are kept (resumable).
    scale : {"tiny", "small", "paper"}
        Sizes of the runs (README: what each scale can judge).
    progress : bool
        Show progress bars.

    Returns
    -------
    DataFrame or None
        The claims table (None on MPI ranks > 0).
    """
    out_dir = Path(out_dir)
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
    table.to_csv(out_dir / "claims.csv", index=False)
    return table
