"""bedarmor's plugin pair style (`bedarmor/granular`, contact_engine = 'lean') against LAMMPS's
`pair granular` + `fix wall/gran` with the same law, on the rules of issue 22 written before the
runs: single contacts and a 160-grain scene agree to round-off; a restart mid-contact continues as
pair granular's does; two MPI ranks give what one gives; LIGGGHTS's law keeps a displacement."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bedarmor.dem import contact
from bedarmor.dem.settings import dem_config

SCENE = Path(__file__).with_name("dem_scene.py")
STEPS = 3000  # 15 ms: the grains fall, collide, slide and pile on the floor


def scene(tmp_path, engine, law="mindlin/force", ranks=1, restart_at=None, then=None):
    out = tmp_path / f"{engine}-{law.replace('/', '_')}-{ranks}-{restart_at}-{then}.npz"
    command = [sys.executable, str(SCENE), engine, law, str(STEPS), str(out)]
    if restart_at is not None:
        command += ["--restart-at", str(restart_at)] + (["--then", then] if then else [])
    if ranks > 1:
        command = [os.path.join(os.path.dirname(sys.executable), "mpirun"), "-np", str(ranks), *command]
    subprocess.run(command, check=True, capture_output=True, timeout=300)
    return dict(np.load(out))


def largest_gap(a, b):
    return {name: float(np.abs(a[name] - b[name]).max()) for name in ("x", "v", "omega")}


# Round-off after 3000 steps of a chaotic pile: measured 1.4e-15 m, 6e-15 m/s, 1.5e-11 rad/s
# (scales 0.04 m, 0.5 m/s, 200 rad/s); a law that differs anywhere differs by far more.
ROUND_OFF = {"x": 1e-12, "v": 1e-11, "omega": 1e-8}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scene")
    return {
        "granular": scene(folder, "granular"),
        "lean": scene(folder, "lean"),
        "granular-restart": scene(folder, "granular", restart_at=1500),
        "lean-restart": scene(folder, "lean", restart_at=1500),
        "granular-then-lean": scene(folder, "granular", restart_at=1500, then="lean"),
        "lean-2": scene(folder, "lean", ranks=2),
        "history": scene(folder, "lean", "history"),
        "history-2": scene(folder, "lean", "history", ranks=2),
    }


def test_the_lean_style_moves_every_grain_as_pair_granular_does(runs):
    gap = largest_gap(runs["lean"], runs["granular"])
    assert all(gap[k] < ROUND_OFF[k] for k in gap), gap
    assert runs["lean"]["x"][:, 2].max() < 0.039  # the grains fell and piled: contacts were exercised


def test_a_restart_mid_contact_continues_as_pair_granular_s(runs):
    gap = largest_gap(runs["lean-restart"], runs["granular-restart"])
    assert all(gap[k] < ROUND_OFF[k] for k in gap), gap
    # both continue from the restart as closely to the unbroken run as pair granular's history allows
    # (6.5e-9 m: LAMMPS's restart re-sets the run up); a lost history would move grains by far more
    assert largest_gap(runs["lean-restart"], runs["lean"])["x"] < 1e-7


def test_a_pair_granular_run_goes_on_with_the_lean_style_and_its_histories(runs):
    """read_restart of a pair granular + fix wall/gran run, then the lean style: it takes over the
    contact and wall histories, and moves the grains as pair granular's own continuation does."""
    gap = largest_gap(runs["granular-then-lean"], runs["granular-restart"])
    assert all(gap[k] < ROUND_OFF[k] for k in gap), gap


@pytest.mark.parametrize("law", ["lean", "history"])
def test_two_mpi_ranks_give_what_one_gives(runs, law):
    gap = largest_gap(runs[f"{law}-2"], runs[law])
    assert all(gap[k] < ROUND_OFF[k] for k in gap), gap


def test_liggghts_s_law_is_another_law(runs):
    assert largest_gap(runs["history"], runs["lean"])["x"] > 1e-6


@pytest.mark.parametrize("wall", [True, False], ids=["wall", "pair"])
@pytest.mark.parametrize("slip", [1.0, 4.0], ids=["sticking", "sliding"])
def test_single_impacts_leave_as_pair_granular_s(wall, slip):
    v_n = 0.1 if wall else 0.001
    exits = [
        contact.impact(dem_config({"contact_engine": e}, preset_name="tiny"), v_n, slip * v_n, wall=wall)
        for e in ("granular", "lean")
    ]
    for name in ("normal", "tangential", "spin"):
        assert getattr(exits[1], name) == pytest.approx(getattr(exits[0], name), rel=1e-9, abs=1e-15)


def test_liggghts_s_history_returns_under_load_cycles_that_never_slide():
    """LIGGGHTS's `tangential history` stores the displacement (F_t = k_t(delta) x): a no-slip load
    cycle brings the grain back (LIGGGHTS 3.8 itself: -0.002 um per cycle, docs/dem.md), where the
    incremental mindlin/force walks by the loop integral of dF_t / k_t."""
    values = {"restitution": 0.06, "contact_engine": "lean", "tangential_law": "history"}
    config = dem_config(values, preset_name="tiny")
    theory = contact.incremental_cycle_drift(config)
    assert abs(contact.load_cycle_drift(config)) < 0.05 * abs(theory)


def test_liggghts_s_law_needs_the_lean_style():
    with pytest.raises(Exception, match="contact_engine = 'lean'"):
        dem_config({"tangential_law": "history", "contact_engine": "granular"}, preset_name="tiny")


def test_a_changed_source_names_another_plugin(tmp_path, monkeypatch):
    from bedarmor.dem import plugin

    before = plugin.plugin_path()
    changed = tmp_path / "bedarmor_granular.cpp"
    changed.write_text(plugin.SOURCE.read_text() + "\n// changed\n")
    monkeypatch.setattr(plugin, "SOURCE", changed)
    assert plugin.plugin_path() != before and plugin.plugin_path().parent == before.parent


def test_a_missing_compiler_is_one_sentence_with_the_fix(tmp_path, monkeypatch):
    from bedarmor.dem import plugin
    from bedarmor.errors import InputError

    monkeypatch.setenv("BEDARMOR_PLUGIN_DIR", str(tmp_path))
    monkeypatch.setenv("CXX", "no-such-compiler")
    monkeypatch.setenv("PATH", str(tmp_path))  # neither g++ nor c++ can be found
    with pytest.raises(InputError, match="needs a C\\+\\+ compiler: install g\\+\\+"):
        plugin.build()
    assert not any(tmp_path.iterdir())  # nothing half-built is left behind


def test_a_run_switches_from_pair_granular_to_the_lean_style_and_not_back(tmp_path):
    """One fingerprint for both engines under LAMMPS's law: a pair granular run resumes on the lean
    style with its histories (provenance names the engine of each resume); the way back would lose
    them, and is refused in one sentence."""
    import json
    import time
    from dataclasses import replace

    from bedarmor.dem.run import run_dem
    from bedarmor.errors import InputError

    values = {"shear_time": 0.2, "restart_interval": 0.1, "output_interval": 0.02}
    config = dem_config({**values, "contact_engine": "granular"}, preset_name="tiny")
    out = tmp_path / "run"
    run_dem(config, out, progress=False, deadline=time.time())  # stops at its first restart file
    lean = replace(config, contact_engine="lean")
    run_dem(lean, out, resume=True, progress=False, deadline=time.time())
    made = json.loads((out / "provenance.json").read_text())
    assert made["engine"] == "lean" and made["resumes"][-1]["engine"] == "lean"
    with pytest.raises(InputError, match="keep contact_engine = 'lean'"):
        run_dem(config, out, resume=True, progress=False)
