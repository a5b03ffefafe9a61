"""`bedarmor reproduce`: run each available stage and write report.md with the claims table."""

import time
from pathlib import Path

import pandas as pd

from bedarmor import __version__, physics
from bedarmor.config import to_toml
from bedarmor.continuum.paper import estimates
from bedarmor.report.continuum import reproduce_continuum

FIELD_RANGE_HOURS = (1.0, 2.0)  # the paper's field-scale t_adv


def field_scale_claim():
    """Claim 8: t_adv ~ h_bl / (a U_sf) at field scale, against the paper's 1-2 h."""
    low, high = (t / 3600 for t in physics.field_advection_times())
    overlaps = low <= FIELD_RANGE_HOURS[1] and high >= FIELD_RANGE_HOURS[0]
    return pd.DataFrame(
        [dict(claim="Field-scale armoring time t_adv = h_bl/(a U_sf), h_bl = 3-5 d, d = 1 cm, U_sf = 1 cm/s, a = 1e-3",
              measured=f"{low:.2f}-{high:.2f} h", paper="1-2 h", holds=bool(overlaps))]
    )


def markdown_table(table):
    """A claims DataFrame as a Markdown table."""
    lines = ["| claim | measured now | paper | holds |", "| --- | --- | --- | --- |"]
    for row in table.itertuples():
        lines.append(f"| {row.claim} | {row.measured} | {row.paper} | {'yes' if row.holds else 'NO'} |")
    return "\n".join(lines)


def reproduce(out_dir, scale="small"):
    """Run all stages into out_dir; return the combined claims table."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    table = pd.concat([reproduce_continuum(out_dir, scale), field_scale_claim()], ignore_index=True)
    elapsed = time.perf_counter() - start
    (out_dir / "settings.toml").write_text(to_toml({"scale": scale, "paper_estimates": estimates()}))
    figures = sorted(p.name for p in out_dir.glob("*.png"))
    report = [
        "# bedarmor reproduction report",
        "",
        f"bedarmor {__version__}, scale `{scale}`, {elapsed:.1f} s. Verdicts are computed from this run's numbers "
        "with the tolerances stated in `bedarmor/report/continuum.py`.",
        "",
        markdown_table(table),
        "",
        "## Figures",
        "",
        *[f"![{name}]({name})" for name in figures],
        "",
        "Numbers behind the figures: `continuum/*.nc` (phi_l(t, z)), `continuum/*_armor.csv` (metrics), "
        "`continuum/runs.csv` (inputs of each run); settings in `settings.toml`.",
        "",
    ]
    (out_dir / "report.md").write_text("\n".join(report))
    table.to_csv(out_dir / "claims.csv", index=False)
    return table
