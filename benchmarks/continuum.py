"""Continuum solver speed and accuracy against FiPy and py-pde (issue: foundation, 'Speed').

Case: uniform coefficients S = 1, D = 0.02 (Pe = 50), phi0 = 1/3, no-flux ends, t = 0.4714743
(half-way to steady state). For each package and increasing resolution, print the wall time and
the L1 error against the exact solution (bedarmor.continuum.exact), then the fastest time to reach
L1 = 1e-3, 1e-4 and 1e-6 and the ratio to bedarmor. Also times the five paper runs.

    python benchmarks/continuum.py [--budget SECONDS_PER_PEER]
Needs the bench extra (pip install -e .[bench]) for the peers; a missing peer is reported and skipped.
"""

import argparse
import time
import warnings

import numpy as np

from bedarmor.continuum.exact import exact_cell_averages
from bedarmor.continuum.solver import cell_faces, solve

S, D, PHI0, T_END = 1.0, 0.02, 1 / 3, 0.4714743
TARGETS = (1e-3, 1e-4, 1e-6)
_exact_cache = {}


def exact(n):
    if n not in _exact_cache:
        _exact_cache[n] = exact_cell_averages(S, D, PHI0, T_END, cell_faces(n))
    return _exact_cache[n]


def l1(values, n):
    return float(np.mean(np.abs(np.asarray(values) - exact(n))))


def bedarmor_solve(n, rtol):
    return solve(
        np.full(n, PHI0), np.full(n + 1, S), np.full(n + 1, D), [0.0, T_END], rtol=rtol, atol=rtol * 1e-2
    )[-1]


def fipy_solve(n, steps):
    import fipy

    mesh = fipy.Grid1D(nx=n, dx=1.0 / n)
    phi = fipy.CellVariable(mesh=mesh, value=PHI0, hasOld=True)
    velocity = (S * (1.0 - phi.faceValue)) * [[1.0]]
    equation = fipy.TransientTerm() == fipy.DiffusionTerm(D) - fipy.CentralDifferenceConvectionTerm(
        coeff=velocity
    )
    dt = T_END / steps
    for _ in range(steps):
        phi.updateOld()
        for _sweep in range(3):
            equation.sweep(var=phi, dt=dt)
    return np.array(phi.value)


def pypde_solver(n):
    """py-pde as its documentation suggests: the equation built once per grid (its numba kernels
    compiled once), explicit adaptive Runge-Kutta, and per-operator ghost points (`bc_ops`) that
    make the total flux vanish at each wall: zero derivative for the Laplacian and a zero value of
    the advected flux S c (1 - c) for d_dx, so the wall-face flux of both terms is 0 and mass is
    conserved to round-off (a derivative condition on the value, applied to both operators, lost
    mass and converged at first order)."""
    import pde

    grid = pde.CartesianGrid([[0.0, 1.0]], n)
    eq = pde.PDE(
        {"c": f"{D} * laplace(c) - d_dx({S} * c * (1 - c))"},
        bc_ops={"c:laplace": {"derivative": 0}, "c:d_dx": {"value": 0}},
    )

    def solve_to(tolerance):
        state = pde.ScalarField(grid, PHI0)
        result = eq.solve(
            state,
            t_range=T_END,
            solver="explicit",
            scheme="rk",
            adaptive=True,
            tolerance=tolerance,
            tracker=None,
        )
        return np.array(result.data)

    return solve_to


def sweep(name, attempts, budget):
    """Run attempts (n, knob, callable) in order until the time budget is spent; return rows."""
    rows, spent = [], 0.0
    for n, knob, run in attempts:
        if spent > budget:
            break
        try:
            run()  # warm-up (numba compilation in py-pde and bedarmor), not timed
        except Exception as err:  # a peer failing at a resolution is a result, not a crash
            print(f"{name:9s} n={n:5d} {knob}: failed ({type(err).__name__}: {err})")
            break
        start = time.perf_counter()
        values = run()
        elapsed = time.perf_counter() - start
        spent += 2 * elapsed
        error = l1(values, n)
        mass = abs(float(np.mean(values)) - PHI0)
        rows.append((n, knob, elapsed, error, mass))
        print(
            f"{name:9s} n={n:5d} {knob:>12s}: {elapsed:8.3f} s  L1 = {error:.2e}  |mass error| = {mass:.1e}",
            flush=True,
        )
    return rows


def fastest(rows, target):
    times = [elapsed for _n, _k, elapsed, error, _m in rows if error <= target]
    return min(times) if times else None


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--budget", type=float, default=100.0, help="seconds of solving per peer (default 100)"
    )
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    results = {}
    results["bedarmor"] = sweep(
        "bedarmor",
        [
            (n, f"rtol={r:.0e}", lambda n=n, r=r: bedarmor_solve(n, r))
            for n, r in [
                (50, 1e-6),
                (100, 1e-7),
                (130, 1e-7),
                (200, 1e-8),
                (400, 1e-9),
                (800, 1e-10),
                (1600, 1e-11),
                (2000, 1e-11),
            ]
        ],
        args.budget,
    )
    try:
        import fipy  # noqa: F401

        results["FiPy"] = sweep(
            "FiPy",
            [
                (n, f"steps={k}", lambda n=n, k=k: fipy_solve(n, k))
                for n, k in [(50, 50), (100, 200), (200, 800), (400, 3200), (800, 12800)]
            ],
            args.budget,
        )
    except ImportError:
        print("FiPy not installed: pip install -e .[bench]")
    try:
        import pde  # noqa: F401

        solvers = {n: pypde_solver(n) for n in (100, 200, 400, 800, 1600)}
        results["py-pde"] = sweep(
            "py-pde",
            [
                (n, f"tol={r:.0e}", lambda n=n, r=r: solvers[n](r))
                for n, r in [(100, 1e-5), (200, 1e-6), (400, 1e-7), (800, 1e-8), (1600, 1e-9)]
            ],
            args.budget,
        )
    except ImportError:
        print("py-pde not installed: pip install -e .[bench]")

    print("\nwall time [s] to reach an L1 error (— = not reached within the budget)")
    print(f"{'package':10s}" + "".join(f"{t:>12.0e}" for t in TARGETS))
    for name, rows in results.items():
        print(
            f"{name:10s}"
            + "".join(f"{fastest(rows, t):12.3f}" if fastest(rows, t) else f"{'—':>12s}" for t in TARGETS)
        )
    ours = fastest(results["bedarmor"], 1e-4)
    peers = sorted(
        (fastest(rows, 1e-4), name)
        for name, rows in results.items()
        if name != "bedarmor" and fastest(rows, 1e-4)
    )
    if ours and peers:
        best, name = peers[0]
        print(
            f"\nat L1 = 1e-4 bedarmor is {best / ours:.0f} times faster than the fastest peer, {name} "
            f"({best:.3f} s vs {ours:.4f} s)"
        )

    from bedarmor.continuum.model import run
    from bedarmor.continuum.paper import paper_runs

    configs = [p.config for p in paper_runs()]
    run(configs[0])  # compile
    start = time.perf_counter()
    for config in configs:
        run(config)
    print(
        f"the five paper runs (24 h, {configs[0].solver.n_cells} cells, {configs[0].solver.n_out} outputs "
        f"each): {time.perf_counter() - start:.2f} s"
    )


if __name__ == "__main__":
    main()
