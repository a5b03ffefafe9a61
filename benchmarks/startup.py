"""The CLI's answer time (issue 23, part 4): `bedarmor --help`, every `bedarmor X --help`, and
`bedarmor model run` on the README's config, wall time from a fresh process, start-up included;
beside them the solve itself, timed in-process on the same config (the peer here is the work the
command has to do). Goals: --help < 0.5 s, model run < 1.5 s.

    python benchmarks/startup.py [--repeats 5]

Prints the median and the best of the repeats; run it on an otherwise idle machine.
"""

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

README_CONFIG = """[model]
beta_hat = 13.0
S_r = 0.35
ratio = 318
z_c_hat = 0.58
phi0 = 0.3333
[solver]
n_cells = 200
t_end = 267
n_out = 201
[scales]
H = 0.02325
L = 1.068
u_mean = 3.3e-3
"""
GROUPS = ("model", "dem", "images", "analyze", "experiment", "reproduce", "scale")


def wall(command, repeats):
    """(median, best) wall time [s] of a command run in a fresh process."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def solve_time(config_path, repeats):
    """(median, best) in-process time [s] of the model run alone (imports done, kernels warm)."""
    from bedarmor.continuum.model import run
    from bedarmor.continuum.settings import load_config

    config = load_config(config_path)
    run(config)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run(config)
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main():
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    cli = [sys.executable, "-m", "bedarmor.cli"]
    rows = [("bedarmor --help", wall([*cli, "--help"], args.repeats), 0.5)]
    rows += [(f"bedarmor {g} --help", wall([*cli, g, "--help"], args.repeats), 0.5) for g in GROUPS]
    with tempfile.TemporaryDirectory() as folder:
        config = Path(folder) / "run.toml"
        config.write_text(README_CONFIG)
        command = [*cli, "model", "run", str(config), "-o", str(Path(folder) / "phi.nc")]
        rows.append(("bedarmor model run README.toml", wall(command, args.repeats), 1.5))
        solve = solve_time(config, args.repeats)
    print(f"{'command':36s} {'median [s]':>10s} {'best [s]':>9s} {'goal [s]':>9s}")
    for name, (median, best), goal in rows:
        print(f"{name:36s} {median:10.3f} {best:9.3f} {goal:9.1f}  {'ok' if median < goal else 'OVER'}")
    median, best = rows[-1][1]
    print(f"{'model run: the solve alone':36s} {solve[0]:10.3f} {solve[1]:9.3f}")
    print(f"start-up and I/O / solve: {median / solve[0]:.1f}x")


if __name__ == "__main__":
    main()
