"""The ensemble of a joined study (issue 22 part 3, issue 31): means and standard errors over seeds,
the claims over seeds by the round-4 rules (docs/parameters.md), each seed's numbers beside them,
the interpolation peer of a held-out speed, and the figures of the seeds and of a prediction."""

from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from bedarmor.dem.legs import profile_fit
from bedarmor.measure import kinematics as kin
from bedarmor.report.dem import paper_case, paper_model_series

ENSEMBLE_KEYS = (
    "q",
    "thickness_end",
    "thickness_solid_end",
    "calibrated_rms",
    "calibrated_end_gap",
    "z_c",
    "beta_hat",
    "stage_ratio",
    "bic_margin",
)


# judged at each speed (4 compares the speeds); 4b-out: each seed predicted from the others' kinematics
ENSEMBLE_CLAIMS = ("3a", "3b", "3c", "3d", "4b", "4b-out", "5", "6")


PER_SEED = {  # claim: the numbers.csv column shown per seed beside its verdict, its factor and unit
    "3a": ("q", 1e3, "mm/s"),
    "3b": ("z_c", 1e3, "mm"),
    "3c": ("phi_below_end", 1.0, ""),
    "3d": ("stage_ratio", 1.0, ""),
    "4b": ("calibrated_rms", 1.0, "d_s"),
    "4b-out": ("calibrated_rms", 1.0, "d_s"),
    "5": ("alpha_deep_rise", 1.0, ""),
    "6": ("ratio", 1.0, ""),
    "4": ("thickness_end", 1e3, "mm"),
}


def ensemble_table(numbers):
    """Per speed: mean, standard error (SD / sqrt(n), NaN for one seed) and n of each ENSEMBLE_KEYS."""
    rows = []
    for speed, group in numbers.groupby("u_top"):
        row = {"u_top": speed, "seeds": len(group)}
        for key in ENSEMBLE_KEYS:
            values = (
                pd.to_numeric(group.get(key), errors="coerce").dropna() if key in group else pd.Series([])
            )
            row[key] = float(values.mean()) if len(values) else np.nan
            row[f"{key}_se"] = float(values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else np.nan
        rows.append(row)
    return pd.DataFrame(rows)


def mean_se(values):
    """(mean, standard error SD / sqrt(n), n) of the finite values."""
    values = pd.to_numeric(pd.Series(values), errors="coerce").to_numpy(float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return np.nan, np.nan, 0
    se = values.std(ddof=1) / np.sqrt(values.size) if values.size > 1 else np.nan
    return float(values.mean()), float(se), int(values.size)


def mean_series(folders, name, column):
    """The seeds' mean of a time series (CSV `name` in each folder, indexed by t) on the first's times."""
    tables = [pd.read_csv(Path(f) / name, index_col="t")[column] for f in folders]
    t = tables[0].index.to_numpy(float)
    return pd.Series(
        np.mean([np.interp(t, s.index.to_numpy(float), s.to_numpy(float)) for s in tables], axis=0),
        index=pd.Index(t, name="t"),
    )


def mean_profile(folders):
    """The seeds' mean u_x profile [m/s] on the heights z [m] every seed has (each joined run's
    kinematics/profiles.csv), with u_x_se the standard error across the seeds (SD / sqrt(n))."""
    columns = []
    for folder in folders:
        profile = pd.read_csv(Path(folder) / "kinematics" / "profiles.csv", index_col="z")["u_x"]
        profile.index = np.round(profile.index.to_numpy(float), 9)  # one bin grid, whatever the last bits
        columns.append(profile)
    table = pd.concat(columns, axis=1).dropna()
    spread = table.std(axis=1, ddof=1) / np.sqrt(table.shape[1])
    return pd.DataFrame({"u_x": table.mean(axis=1), "u_x_se": spread}).rename_axis("z")


def mean_profile_fit(rows, folders):
    """3b over seeds: the two-zone fit of the seeds' mean u_x profile (errors: their scatter) below
    their mean top, with creep's mean u_x below its z_c, as the dict `verdicts.exponential_then_creep`
    takes (None with too few moving bins), and that top [m]."""
    profile = mean_profile(folders)
    top = float(np.mean(rows["z_s"]))
    fit = profile_fit(profile, top)
    if fit is None:
        return None, top
    creep = kin.creep_velocity(profile, fit.z_c) if fit.accepted else (np.nan, np.nan)
    return {
        **fit.as_dict(),
        "fit_accepted": fit.accepted,
        "fit_why": fit.why,
        "u_creep": creep[0],
        "u_creep_se": creep[1],
    }, top


def fit_text(fit):
    """The mean profile's fit (form, beta H, z_c, creep u_x) as text."""
    if fit is None:
        return "no velocity fit of the seeds' mean profile (too few moving bins)"
    return (
        f"the seeds' mean profile: {fit['form']} fit, beta H {fit['beta_hat']:.1f}, "
        f"z_c {fit['z_c'] * 1e3:.1f} +- {fit['z_c_stderr'] * 1e3:.1f} mm, "
        f"creep u_x {fit['u_creep'] * 1e3:.4f} +- {fit['u_creep_se'] * 1e3:.4f} mm/s"
    )


def deep_rise(rows):
    """Each run's deep MSD exponent rise, alpha_deep_long - alpha_deep_short (NaN where absent)."""
    column = lambda name: pd.to_numeric(rows.get(name, np.nan), errors="coerce")
    return column("alpha_deep_long") - column("alpha_deep_short")


def armor_source(folders):
    """(armor CSV name, what it measures) that every seed's joined folder has: armor_volume.csv (every
    bed grain over the whole cell, round 4's least noisy signal) where all have it, else armor.csv
    (the virtual sheets, all that the seeds sheared before 2026-12-21 kept)."""
    if all((Path(f) / "armor_volume.csv").exists() for f in folders):
        return "armor_volume.csv", "phi_l_volume.nc", "every bed grain over the cell"
    return "armor.csv", "phi_l.nc", "the virtual sheets"


def seed_scores(folders, armor_name, speed, d_small):
    """Each seed's `score_prediction` of the model calibrated from its own kinematics against its
    solid-equivalent armor (references: no armor, straight growth and the paper's model at the drive)."""
    from bedarmor.measure.score import score_prediction

    scores = []
    for k, folder in enumerate(folders):
        source = pd.read_csv(Path(folder) / armor_name, index_col="t")["thickness_solid"]
        model = pd.read_csv(Path(folder) / "model_calibrated_armor.csv", index_col="t")["thickness_solid"]
        paper = paper_model_series(speed, source.index)
        references = {} if paper is None else {"the paper's model": paper["thickness_solid"]}
        scores.append(score_prediction(model, source, references, scale=d_small, seed=k))
    return scores


def out_of_sample_scores(folders, armor_name, speed, d_small):
    """Leave one seed out (issue 31 part 2): each seed's armor predicted by the model calibrated from
    the other seeds' kinematics (`continuum.calibrate.pooled_calibration`: their means, with this
    seed's own top, first profile and span), run and scored as `seed_scores`; the predicted series
    is written beside the seed's (joined/model_left_out_armor.csv)."""
    from bedarmor.continuum.calibrate import pooled_calibration
    from bedarmor.continuum.model import run as run_model
    from bedarmor.continuum.settings import load_config
    from bedarmor.measure.armor import armor_metrics
    from bedarmor.measure.score import score_prediction

    if not all((Path(f) / "model_calibrated.toml").exists() for f in folders):
        return []  # a seed without a calibration (no accepted velocity fit): not judged
    configs = [load_config(Path(f) / "model_calibrated.toml") for f in folders]
    scores = []
    for k, folder in enumerate(folders):
        source = pd.read_csv(Path(folder) / armor_name, index_col="t")["thickness_solid"]
        model = run_model(pooled_calibration(configs[:k] + configs[k + 1 :], configs[k]))
        metrics = armor_metrics(model, z_s=model.attrs.get("z_s", float(model["z"].max())))
        metrics.index = metrics.index + float(source.index[0])
        metrics.to_csv(Path(folder) / "model_left_out_armor.csv")
        paper = paper_model_series(speed, source.index)
        references = {} if paper is None else {"the paper's model": paper["thickness_solid"]}
        scores.append(score_prediction(metrics["thickness_solid"], source, references, scale=d_small, seed=k))
    return scores


def speed_verdicts(rows, folders, scale, config, fit, top, speed):
    """({claim: Verdict}, {claim: what the ensemble measured, as text}) at one speed over its seeds,
    by the round-4 rules (docs/parameters.md); fit, top: `mean_profile_fit` of the seeds."""
    from bedarmor.continuum.paper import estimates
    from bedarmor.measure.armor import depletion_zones
    from bedarmor.measure.score import ensemble_skill
    from bedarmor.measure.stages import stage_test
    from bedarmor.report import verdicts as v

    short = v.enough_seeds(len(rows))
    if short is not None:
        return dict.fromkeys(ENSEMBLE_CLAIMS, short), {}
    column = lambda key: pd.to_numeric(rows[key], errors="coerce") if key in rows else rows["seed"] * np.nan
    armor_name, field_name, signal = armor_source(folders)
    out = {"3a": v.rise_round4(column("q"), column("separation_end"))}
    out["3b"] = v.exponential_then_creep([fit], [top])
    zones = pd.DataFrame(
        [
            depletion_zones(
                xr.load_dataset(Path(f) / field_name),
                pd.read_csv(Path(f) / armor_name, index_col="t"),
                2 * config.d_small,
                config.d_large,
            )
            for f in folders
        ]
    )
    out["3c"] = v.depletion_round4(zones["zone_retained"], zones["deep_retained"] - zones["zone_retained"])
    thickness = mean_series(folders, armor_name, "thickness")
    stages = stage_test(thickness.index, thickness.to_numpy() / config.d_small, seeds=len(folders))
    out["3d"] = (
        v.stage_verdict(stages)
        if scale in v.JUDGING_SCALES
        else v.Verdict(None, f"a slow stage cannot show in the {scale} scale's few seconds")
    )
    skill = ensemble_skill(seed_scores(folders, armor_name, speed, config.d_small))
    out["4b"] = v.skill_verdict(skill)
    left_out = ensemble_skill(out_of_sample_scores(folders, armor_name, speed, config.d_small))
    out["4b-out"] = v.skill_verdict(left_out)
    out["5"] = v.msd_round4(
        column("alpha_shallow_short"),
        column("alpha_deep_short"),
        column("alpha_deep_long"),
        column("depth_deep"),
        column("z_s"),
        config.d_large,
    )
    out["6"] = v.ratio_round4(column("u_z_bedload"), column("ratio"), estimates()["ratio"])
    measured = {
        "3b": fit_text(fit),
        "3c": f"retained share below the armor {v.interval_text(v.mean_interval(zones['zone_retained']))}, "
        f"in the bed beneath {v.interval_text(v.mean_interval(zones['deep_retained']))} ({signal})",
        "3d": f"the seeds' mean phi_l thickness ({signal}): onset {stages.onset:.3g} s, rapid/slow "
        f"{stages.ratio:.3g}, p = {stages.p_value:.3f}, power {stages.power:.2f}, noise SD "
        f"{stages.noise_sd:.2f} d_s (lag-1 {stages.noise_rho:.2f})",
        "4b": f"skill of each seed's calibrated model ({signal}, solid-equivalent), power "
        f"{skill['power']:.2f}: "
        + "; ".join(f"against {k} {v.interval_text(i)}" for k, i in skill["skill"].items()),
        "4b-out": f"skill of the model calibrated from the other seeds' kinematics, each seed left out "
        f"({signal}, solid-equivalent), power {left_out['power']:.2f}: "
        + "; ".join(f"against {k} {v.interval_text(i)}" for k, i in left_out["skill"].items()),
    }
    return out, measured


def ensemble_claims(numbers, out, scale, config):
    """The column claims over seeds (docs/parameters.md, "Ensemble rules"), one row per claim with
    the verdict at each speed and overall; `numbers` is numbers.csv (one row per run)."""
    from bedarmor.report import verdicts as v

    per_speed, measured, ends = {}, {}, {}
    for speed, rows in numbers.groupby("u_top"):
        folders = [Path(out) / "runs" / name / "joined" for name in rows["run"]]
        label = f"u_top {speed:g}"
        per_speed[label], measured[label] = speed_verdicts(
            rows, folders, scale, config, *mean_profile_fit(rows, folders), speed
        )
        ends[speed] = (rows, folders)
    table = []
    for claim in ENSEMBLE_CLAIMS:
        verdict = v.each_speed({k: verdicts[claim] for k, verdicts in per_speed.items()})
        table.append(
            {
                "id": claim,
                "verdict": verdict.text,
                "why": verdict.why,
                "seeds": ", ".join(f"u_top {speed:g}: {len(end[0])}" for speed, end in ends.items()),
                "measured": " | ".join(
                    f"{k}: {texts[claim]}" for k, texts in measured.items() if claim in texts
                ),
                "per_seed": seed_values(numbers, claim),
            }
        )
    if len(ends) == 2:
        verdict, text = claim_4(*(ends[speed] for speed in sorted(ends)), sorted(ends), config)
        table.append(
            {
                "id": "4",
                "verdict": verdict.text,
                "why": verdict.why,
                "seeds": " / ".join(str(len(ends[speed][0])) for speed in sorted(ends)),
                "measured": text,
                "per_seed": seed_values(numbers, "4"),
            }
        )
    return pd.DataFrame(table)


def paper_model_skill(rows, folders, speed, config):
    """(Verdict, text) of the paper's model (the Table S1 run at this drive) as a prediction of each
    seed's phi_l armor at matched surface displacement (`paper_model_series` with the seed's U_s;
    docs/parameters.md, "4 at matched surface displacement"), by `ensemble_skill`; not judged where
    the paper has no run at this drive, fewer than MIN_SEEDS seeds have an accepted velocity fit, or
    the model has no armor over the matched span."""
    from bedarmor.continuum.predict import surface_velocity
    from bedarmor.measure.intervals import MIN_SEEDS
    from bedarmor.measure.score import ensemble_skill, score_prediction
    from bedarmor.report import verdicts as v

    armor_name = armor_source(folders)[0]
    label = f"u_top {speed:g}"
    if paper_case(speed) is None:
        return v.Verdict(
            None, f"{label}: the paper has no model run at this drive"
        ), f"{label}: no Table S1 run"
    pairs = [
        (pd.read_csv(Path(f) / armor_name, index_col="t")["thickness"], surface_velocity(f)) for f in folders
    ]
    pairs = [(series, U_s) for series, U_s in pairs if U_s is not None]
    if len(pairs) < MIN_SEEDS:
        why = f"{label}: {len(pairs)} seeds have an accepted velocity fit (U_s), under {MIN_SEEDS}"
        return v.Verdict(None, why + " (not judged)"), why
    papers = [paper_model_series(speed, series.index, U_s) for series, U_s in pairs]
    reach = ", ".join(f"{p['t_model'].iloc[-1]:.0f}" for p in papers)
    if not max(p["thickness"].max() for p in papers) > 0:
        return (
            v.Verdict(None, f"{label}: the paper's model has no armor over the matched span (not judged)"),
            f"{label}: the Table S1 model has no armor by its matched times {reach} s",
        )  # fmt: skip
    skill = ensemble_skill(
        [
            score_prediction(paper["thickness"], series, scale=config.d_small, seed=k)
            for k, (paper, (series, _)) in enumerate(zip(papers, pairs))
        ]
    )
    ends = ", ".join(f"{p['thickness'].iloc[-1] * 1e3:.2f}" for p in papers)
    text = (
        f"{label}: at matched surface displacement (model times to {reach} s) the Table S1 model ends at "
        f"{ends} mm; skill "
        + "; ".join(f"against {k} {v.interval_text(i)}" for k, i in skill["skill"].items())
    )
    return v.Verdict(v.skill_verdict(skill).holds, f"{label}: {skill['why']}"), text


def claim_4(slow, fast, speeds, config):
    """4 over seeds (round 4): the DEM against the model reconstructed from Table S1 (the paper's
    experiments' series are not published): thicker at the higher drive (`thicker_round4`), and the
    Table S1 model's skill as a prediction of the seeds' armor at each drive; (Verdict, text)."""
    from bedarmor.report import verdicts as v

    ordering = v.thicker_round4(slow[0]["thickness_end"], fast[0]["thickness_end"])
    parts = [
        paper_model_skill(rows, folders, speed, config)
        for (rows, folders), speed in zip((slow, fast), speeds)
    ]
    verdict = ordering if ordering.holds is False else v.all_of([ordering, *(p[0] for p in parts)])
    text = " | ".join([ordering.why, *(p[1] for p in parts)])
    return verdict, "the DEM against the model reconstructed from Table S1: " + text


def seed_values(numbers, claim):
    """The claim's number (PER_SEED) for each seed and its mean +- standard error, per speed, as text;
    numbers: numbers.csv (one row per run)."""
    column, factor, unit = PER_SEED[claim]
    numbers = numbers.assign(alpha_deep_rise=deep_rise(numbers))
    parts = []
    for speed, rows in numbers.groupby("u_top"):
        values = (
            pd.to_numeric(rows[column], errors="coerce") * factor if column in rows else rows["seed"] * np.nan
        )
        mean, se, _ = mean_se(values)
        each = ", ".join(f"seed {seed} {value:.3g}" for seed, value in zip(rows["seed"], values))
        spread = f"+- {se:.2g}" if np.isfinite(se) else "(no scatter from one seed)"
        parts.append(f"u_top {speed:g}: {column} {each}; mean {mean:.3g} {spread} {unit}".rstrip())
    return " | ".join(parts)


def figure_seeds(numbers, out, d_small, path):
    """Every seed's armor thickness (phi_l, from the one top) with the seeds' mean, one panel per speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = sorted(numbers["u_top"].unique())
    fig, axes = plt.subplots(1, len(speeds), figsize=(5 * len(speeds), 3.6), sharey=True, squeeze=False)
    for ax, speed in zip(axes[0], speeds):
        rows = numbers[numbers["u_top"] == speed]
        folders = [Path(out) / "runs" / name / "joined" for name in rows["run"]]
        for folder, seed in zip(folders, rows["seed"]):
            series = pd.read_csv(folder / "armor.csv", index_col="t")["thickness"]
            ax.plot(series.index, series / d_small, lw=0.8, alpha=0.6, label=f"seed {seed}")
        mean = mean_series(folders, "armor.csv", "thickness")
        ax.plot(mean.index, mean / d_small, color="k", lw=1.8, label="mean")
        ax.set(title=f"u_top = {speed:g} m/s ({len(rows)} seeds)", xlabel="t [s]")
    axes[0][0].set_ylabel("armor thickness / d_s")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def interpolation_peer(study, u_top, column="thickness_solid"):
    """The trivial peer of a prediction at u_top: at each time, the linear interpolation in u_top of
    the study's two nearest speeds' mean armor series [m] (each speed's seeds' mean)."""
    numbers = pd.read_csv(Path(study) / "numbers.csv")
    speeds = sorted(numbers["u_top"].unique())
    low = max([s for s in speeds if s <= u_top], default=speeds[0])
    high = min([s for s in speeds if s >= u_top], default=speeds[-1])
    means = {}
    for speed in {low, high}:
        folders = [
            Path(study) / "runs" / name / "joined" for name in numbers.loc[numbers["u_top"] == speed, "run"]
        ]
        means[speed] = mean_series(folders, armor_source(folders)[0], column)
    if low == high:
        return means[low]
    w = (u_top - low) / (high - low)
    t = means[low].index.to_numpy(float)
    upper = np.interp(t, means[high].index.to_numpy(float), means[high].to_numpy(float))
    return pd.Series((1 - w) * means[low].to_numpy(float) + w * upper, index=means[low].index)


def runs_joined(numbers, out):
    """The joined folders of a study's runs (numbers.csv's order)."""
    return [Path(out) / "runs" / name / "joined" for name in numbers["run"]]


def prediction_claim(numbers, out, spec, d_small):
    """The `predict` row of a held-out study (docs/parameters.md, row "predict"): the committed
    prediction (spec.prediction/armor.csv, solid-equivalent) against each held-out seed's
    solid-equivalent armor (every bed grain's where every seed has it), by `ensemble_skill` with the
    references no armor, straight growth and the trivial peer (`interpolation_peer` of spec.peer at
    the study's one speed); not judged with fewer than MIN_SEEDS seeds, more than one speed, or a
    peer that is not joined."""
    from bedarmor.measure.intervals import MIN_SEEDS
    from bedarmor.measure.score import ensemble_skill, score_prediction
    from bedarmor.report import verdicts as v

    row = {"id": "predict", "seeds": str(len(numbers)), "per_seed": ""}
    speeds = sorted(numbers["u_top"].unique())
    if len(speeds) != 1 or len(numbers) < MIN_SEEDS or not (spec.peer / "numbers.csv").exists():
        why = (
            f"a held-out study judges one speed over at least {MIN_SEEDS} seeds against a joined peer "
            f"(here {len(speeds)} speeds, {len(numbers)} seeds, peer joined: "
            f"{(spec.peer / 'numbers.csv').exists()})"
        )
        return {**row, "verdict": "not judged", "why": why, "measured": ""}
    folders = runs_joined(numbers, out)
    armor_name, _, signal = armor_source(folders)
    predicted = pd.read_csv(spec.prediction / "armor.csv", index_col="t")["thickness_solid"]
    peer = interpolation_peer(spec.peer, speeds[0])
    scores = [
        score_prediction(
            predicted,
            pd.read_csv(folder / armor_name, index_col="t")["thickness_solid"],
            {"the interpolation of the peer's speeds": peer},
            scale=d_small,
            seed=k,
        )
        for k, folder in enumerate(folders)
    ]
    skill = ensemble_skill(scores)
    verdict = v.skill_verdict(skill)
    measured = (
        f"the prediction at u_top {speeds[0]:g} m/s against {len(folders)} seeds' armor ({signal}, "
        f"solid-equivalent), power {skill['power']:.2f}: "
        + "; ".join(f"against {k} {v.interval_text(i)}" for k, i in skill["skill"].items())
    )
    per_seed = "; ".join(
        f"seed {seed}: rms {score['rms']:.2f} d_s, skill against no armor "
        f"{score['skill']['no armor']['skill']:.2f}"
        for seed, score in zip(numbers["seed"], scores)
        if "no armor" in score["skill"]
    )
    return {**row, "verdict": verdict.text, "why": verdict.why, "measured": measured, "per_seed": per_seed}


def figure_prediction(study, prediction, u_top, path, d_small, column="thickness_solid", seeds=()):
    """The armor predicted at a drive (prediction/armor.csv with its band.csv), the interpolation peer
    and the study's speeds' mean series, against time, in d_s; seeds: joined folders of runs at that
    drive (a held-out study's), drawn each and as their mean on top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    armor = pd.read_csv(Path(prediction) / "armor.csv", index_col="t")[column]
    band = pd.read_csv(Path(prediction) / "band.csv", index_col="t")
    fig, ax = plt.subplots(figsize=(6, 3.8), constrained_layout=True)
    ax.fill_between(band.index, band[f"{column}_low"] / d_small, band[f"{column}_high"] / d_small,
                    color="C3", alpha=0.3, label="the laws' band (16-84 %)")  # fmt: skip
    ax.plot(armor.index, armor / d_small, color="C3", lw=2, label=f"predicted, u_top = {u_top:g} m/s")
    peer = interpolation_peer(study, u_top, column)
    ax.plot(peer.index, peer / d_small, color="k", ls="--", label="interpolation of the seeds' means")
    numbers = pd.read_csv(Path(study) / "numbers.csv")
    for k, (speed, group) in enumerate(numbers.groupby("u_top")):
        folders = [Path(study) / "runs" / name / "joined" for name in group["run"]]
        mean = mean_series(folders, armor_source(folders)[0], column)
        ax.plot(
            mean.index,
            mean / d_small,
            color=f"C{k}",
            lw=1,
            label=f"u_top {speed:g} m/s, mean of {len(group)} seeds",
        )
    if seeds:
        armor_name = armor_source(seeds)[0]
        for k, folder in enumerate(seeds):
            series = pd.read_csv(Path(folder) / armor_name, index_col="t")[column]
            ax.plot(
                series.index,
                series / d_small,
                color="0.5",
                lw=0.6,
                label="held-out seeds" if k == 0 else None,
            )
        mean = mean_series(seeds, armor_name, column)
        ax.plot(mean.index, mean / d_small, color="k", lw=2, label=f"held-out mean of {len(seeds)} seeds")
    ax.set(xlabel="t [s]", ylabel="solid-equivalent armor / d_s", title="armor at a drive never run")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
