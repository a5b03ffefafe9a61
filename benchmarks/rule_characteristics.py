"""Operating characteristics of the round-4 rules (issue 31, part 1): each rule's false-positive rate
on the look-alikes its claim must exclude and its power on true cases, by Monte Carlo at the noise
of the series it judges, measured from a committed study (default docs/studies/column-seeds).

    python benchmarks/rule_characteristics.py [--study DIR] [--trials N] [--out CSV]

Prints one row per rule, speed, seed count and case (look-alike or true), with the share of trials
the rule said yes (FPR for look-alikes, power for true cases) and its binomial standard error, and
writes them to --out (default docs/rule_characteristics.csv). The noise: for 3d the seeds' mean
phi_l thickness series (its SD and lag-1 correlation about its best form, its onset); for 4b each
seed's solid-equivalent series; for the interval rules (3a, 3c, 5, 6) the scatter of each number
between the seeds. A count of n seeds beyond the study's is simulated as n draws at that noise.
"""

# ruff: noqa: B023, E501  (the case tables' lambdas run in the loop that made them; one case a line)
import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd

import bedarmor as ba
from bedarmor.measure import stages
from bedarmor.measure.score import ensemble_skill, noise_of, score_prediction
from bedarmor.measure.stages import binned, fit_forms, refined, simulate, stage_test
from bedarmor.report import verdicts as v
from bedarmor.report.ensemble import armor_source, interpolation_peer, mean_series, paper_model_series

D_SMALL = 1.5e-3


def rate(flags):
    flags = np.asarray(flags, bool)
    p = float(flags.mean()) if flags.size else np.nan
    return p, float(np.sqrt(p * (1 - p) / max(flags.size, 1)))


def row(rule, speed, seeds, case, kind, flags, noise, started):
    p, se = rate(flags)
    return {
        "rule": rule,
        "u_top": speed,
        "seeds": seeds,
        "case": case,
        "kind": kind,
        "yes_rate": p,
        "yes_rate_se": se,
        "trials": len(flags),
        "noise": noise,
        "seconds": round(time.perf_counter() - started, 1),
    }


def stage_rows(folders, speed, trials, rng):
    """3d: the stage test on the seeds' mean series at its own noise, for 3 and 6 seeds."""
    name = armor_source(folders)[0]
    mean = mean_series(folders, name, "thickness") / D_SMALL
    t, h = binned(mean.index, mean.to_numpy())
    fit = fit_forms(t, h[None, :])[0]
    sd, rho = stages.residual_noise(fit, fit.best_form)
    onset = fit.params["two stages"][1]
    truths = {
        form: stages.curve(form, refined(form, fit.params[form], t, h), t)
        for form in ("relaxation", "power law", "line")
    }
    truths["the paper's shape (rapid = 10 x slow)"] = stages.paper_shape(fit, t)
    rows = []
    for seeds in (3, 6):
        scale = sd * np.sqrt(len(folders) / seeds)
        for case, truth in truths.items():
            started = time.perf_counter()
            series = simulate(rng, trials, truth, onset, t, scale, rho, 0.0)
            flags = [
                stage_test(t, s, seed=k, n_sim=100, decide=False).verdict == "yes"
                for k, s in enumerate(series)
            ]
            kind = "power" if "paper" in case else "false positive"
            noise = f"SD {scale:.3f} d_s per 1-s bin, lag-1 {rho:.2f}, onset {onset:.1f} s"
            rows.append(row("3d", speed, seeds, case, kind, flags, noise, started))
            print(rows[-1], flush=True)
    return rows


def skill_rows(folders, other_folders, speed, trials, rng):
    """4b: each seed's source as its smooth form plus its noise; perfect and look-alike predictions,
    the ensemble skill rule over the seeds."""
    name = armor_source(folders)[0]
    seeds = []
    for folder, other in zip(folders, other_folders):
        source = pd.read_csv(Path(folder) / name, index_col="t")["thickness_solid"] / D_SMALL
        t, h = binned(source.index, source.to_numpy())
        _, sd, rho, smooth = noise_of(t, h)
        calibrated = pd.read_csv(Path(other) / "model_calibrated_armor.csv", index_col="t")["thickness_solid"]
        other_speed = np.interp(t, calibrated.index, calibrated.to_numpy() / D_SMALL)
        seeds.append({"t": t, "truth": smooth, "sd": sd, "rho": rho, "other speed": other_speed})
    paper = paper_model_series(speed, seeds[0]["t"])
    reference = (
        None
        if paper is None
        else np.interp(
            seeds[0]["t"], paper.index.to_numpy(float), paper["thickness_solid"].to_numpy() / D_SMALL
        )
    )
    predictions = {
        "perfect (power)": lambda s: s["truth"],
        "no armor": lambda s: np.zeros_like(s["truth"]),
        "a constant at the mean": lambda s: np.full_like(s["truth"], s["truth"].mean()),
        "a ramp to the end": lambda s: np.linspace(0.0, s["truth"][-1], s["truth"].size),
        "twice as thick": lambda s: 2 * s["truth"],
        "half as thick": lambda s: 0.5 * s["truth"],
        "the other speed's calibrated model": lambda s: s["other speed"],
    }
    rows = []
    for case, predict in predictions.items():
        started = time.perf_counter()
        flags = []
        for k in range(trials):
            scores = []
            for j, s in enumerate(seeds):
                measured = simulate(rng, 1, s["truth"], s["t"][0], s["t"], s["sd"], s["rho"], 0.0)[0]
                refs = {} if reference is None else {"the paper's model": reference}
                refs = {n: pd.Series(np.asarray(r), index=s["t"]) for n, r in refs.items()}
                scores.append(
                    score_prediction(
                        pd.Series(predict(s), index=s["t"]),
                        pd.Series(measured, index=s["t"]),
                        refs,
                        seed=k * 7 + j,
                    )
                )
            flags.append(ensemble_skill(scores)["verdict"] == "yes")
        kind = "power" if "perfect" in case else "false positive"
        noise = "per seed SD " + ", ".join(f"{s['sd']:.3f}" for s in seeds) + " d_s"
        rows.append(row("4b", speed, len(seeds), case, kind, flags, noise, started))
        print(rows[-1], flush=True)
    return rows


def seed_noise(folders):
    """(sd, rho) [d_s] of each seed's binned solid-equivalent series about its best form."""
    name = armor_source(folders)[0]
    out = []
    for folder in folders:
        source = pd.read_csv(Path(folder) / name, index_col="t")["thickness_solid"] / D_SMALL
        _, sd, rho, _ = noise_of(*binned(source.index, source.to_numpy()))
        out.append((sd, rho))
    return out


def predict_rows(study, prediction, u_top, folders_of, trials, rng):
    """predict (issue 32): the committed prediction at u_top judged by the ensemble skill rule against
    no armor, straight growth and the interpolation peer, on simulated held-out seeds (a true curve
    plus the AR(1) noise of the study's seeds, cycled over all its speeds' seeds) whose truth is the
    prediction (power) or a look-alike the rule must not pass: the peer itself, half way between the
    prediction and the peer (equal expected error), straight growth to the prediction's end, no armor."""
    peer = interpolation_peer(study, u_top) / D_SMALL
    t = peer.index.to_numpy(float)
    armor = pd.read_csv(Path(prediction) / "armor.csv", index_col="t")["thickness_solid"] / D_SMALL
    predicted = np.interp(t, armor.index.to_numpy(float), armor.to_numpy(float))
    noise = [n for speed in sorted(folders_of) for n in seed_noise(folders_of[speed])]
    truths = {
        "the prediction (power)": predicted,
        "the interpolation peer": peer.to_numpy(float),
        "half way between prediction and peer": 0.5 * (predicted + peer.to_numpy(float)),
        "straight growth to the prediction's end": np.linspace(0.0, predicted[-1], t.size),
        "no armor": np.zeros_like(t),
    }
    refs = {"the interpolation of the peer's speeds": peer}
    text = "per seed SD " + ", ".join(f"{sd:.3f}" for sd, _ in noise) + " d_s (the study's seeds, cycled)"
    rows = []
    for seeds in (3, 6):
        for case, truth in truths.items():
            started = time.perf_counter()
            flags = []
            for k in range(trials):
                scores = []
                for j in range(seeds):
                    sd, rho = noise[j % len(noise)]
                    measured = simulate(rng, 1, truth, t[0], t, sd, rho, 0.0)[0]
                    scores.append(
                        score_prediction(
                            pd.Series(predicted, index=t), pd.Series(measured, index=t), refs, seed=k * 7 + j
                        )
                    )
                flags.append(ensemble_skill(scores)["verdict"] == "yes")
            kind = "power" if "power" in case else "false positive"
            rows.append(row("predict", u_top, seeds, case, kind, flags, text, started))
            print(rows[-1], flush=True)
    return rows


def interval_rows(numbers, folders_of, trials, rng):
    """3a, 3c, 5, 6: each number drawn per seed from a normal of the seeds' mean and SD (true case)
    or with the look-alike's mean, the rule's interval verdict counted, for 3 and 6 seeds."""
    from bedarmor.measure.armor import depletion_zones

    rows = []
    for speed, group in numbers.groupby("u_top"):
        folders = folders_of[speed]
        _, field, _ = armor_source(folders)
        zones = pd.DataFrame(
            [
                depletion_zones(
                    __import__("xarray").load_dataset(Path(f) / field),
                    pd.read_csv(Path(f) / armor_source(folders)[0], index_col="t"),
                    2 * D_SMALL,
                    3e-3,
                )
                for f in folders
            ]
        )
        rise = group["alpha_deep_long"] - group["alpha_deep_short"]
        spreads = {
            "3a q": float(group["q"].std(ddof=1)),
            "3c zone": float(zones["zone_retained"].std(ddof=1)),
            "3c deep - zone": float((zones["deep_retained"] - zones["zone_retained"]).std(ddof=1)),
            "5 rise": float(rise.std(ddof=1)),
            "6 u_z": float(group["u_z_bedload"].std(ddof=1)),
        }
        cases = {
            "3a": [
                ("no rise (q = 0)", "false positive", lambda n: v.interval_verdict(draw(rng, 0.0, "3a q", n, spreads), above=0.0)),
                ("q at the seeds' mean", "power", lambda n: v.interval_verdict(draw(rng, group["q"].mean(), "3a q", n, spreads), above=0.0)),
            ],
            "3c": [
                ("uniform loss (zone = deep, 0.2)", "false positive", lambda n: depletion(rng, 0.2, 0.0, n, spreads)),
                ("a zone at the retention limit (0.2)", "false positive", lambda n: depletion(rng, 0.2, 0.6, n, spreads)),
                ("a depleted zone (0.05, deep 0.95)", "power", lambda n: depletion(rng, 0.05, 0.9, n, spreads)),
            ],
            "5": [
                ("caged plateau (rise 0)", "false positive", lambda n: v.interval_verdict(draw(rng, 0.0, "5 rise", n, spreads), above=v.EXPONENT_RISE)),
                ("a rise at the threshold (0.3)", "false positive", lambda n: v.interval_verdict(draw(rng, v.EXPONENT_RISE, "5 rise", n, spreads), above=v.EXPONENT_RISE)),
                ("caged then diffusive (rise 0.8)", "power", lambda n: v.interval_verdict(draw(rng, 0.8, "5 rise", n, spreads), above=v.EXPONENT_RISE)),
            ],
            "6": [
                ("u_z = 0", "false positive", lambda n: v.interval_verdict(draw(rng, 0.0, "6 u_z", n, spreads), above=0.0)),
                ("u_z at the seeds' mean", "power", lambda n: v.interval_verdict(draw(rng, group["u_z_bedload"].mean(), "6 u_z", n, spreads), above=0.0)),
            ],
        }  # fmt: skip
        for rule, entries in cases.items():
            for case, kind, verdict in entries:
                for seeds in (3, 6):
                    started = time.perf_counter()
                    flags = [verdict(seeds).holds is True for _ in range(trials)]
                    noise = ", ".join(f"{k} SD {s:.3g}" for k, s in spreads.items() if k.startswith(rule))
                    rows.append(row(rule, speed, seeds, case, kind, flags, noise, started))
                    print(rows[-1], flush=True)
    return rows


def draw(rng, mean, key, n, spreads):
    return rng.normal(mean, spreads[key], n)


def depletion(rng, zone, gap, n, spreads):
    zone_values = draw(rng, zone, "3c zone", n, spreads)
    return v.depletion_round4(zone_values, draw(rng, gap, "3c deep - zone", n, spreads))


def markdown(table):
    """The table as markdown: one row per rule, speed, seeds and case."""
    lines = [
        "| rule | u_top [m/s] | seeds | case | kind | yes rate | trials | noise |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in table.itertuples():
        lines.append(
            f"| {r.rule} | {r.u_top:g} | {r.seeds} | {r.case} | {r.kind} | {r.yes_rate:.3f} +- "
            f"{r.yes_rate_se:.3f} | {r.trials} | {r.noise} |"
        )
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--study", type=Path, default=Path("docs/studies/column-seeds"))
    parser.add_argument("--trials", type=int, default=40, help="trials per cell for 3d and 4b (default 40)")
    parser.add_argument("--interval-trials", type=int, default=4000, help="trials per cell for 3a, 3c, 5, 6")
    parser.add_argument("--only", choices=["3d", "4b", "intervals", "predict"], action="append")
    parser.add_argument(
        "--held-out",
        type=Path,
        default=Path("docs/studies/heldout-speed"),
        help="a held-out study (spec.toml with prediction and peer) whose predict rule is characterised",
    )
    parser.add_argument("--out", type=Path, default=Path("docs/rule_characteristics.csv"))
    parser.add_argument("--markdown", action="store_true", help="print --out as a markdown table and stop")
    args = parser.parse_args()
    if args.markdown:
        print(markdown(pd.read_csv(args.out)), end="")
        return
    rng = np.random.default_rng(2026)
    numbers = pd.read_csv(args.study / "numbers.csv")
    folders_of = {
        speed: [args.study / "runs" / name / "joined" for name in group["run"]]
        for speed, group in numbers.groupby("u_top")
    }
    speeds = sorted(folders_of)
    only = set(args.only or ["3d", "4b", "intervals", "predict"])
    rows = []
    if "intervals" in only:
        rows += interval_rows(numbers, folders_of, args.interval_trials, rng)
    for speed in speeds:
        other = folders_of[speeds[-1] if speed == speeds[0] else speeds[0]]
        if "3d" in only:
            rows += stage_rows(folders_of[speed], speed, args.trials, rng)
        if "4b" in only:
            rows += skill_rows(folders_of[speed], other, speed, args.trials, rng)
    if "predict" in only:
        held_out = ba.load_study(args.held_out / "spec.toml")
        rows += predict_rows(
            args.study, held_out.prediction, held_out.speeds[0], folders_of, args.trials, rng
        )
    table = pd.DataFrame(rows)
    if args.out.exists() and args.only:
        old = pd.read_csv(args.out)
        table = pd.concat([old[~old["rule"].isin(table["rule"].unique())], table], ignore_index=True)
    table.to_csv(args.out, index=False)
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
