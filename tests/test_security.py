"""Nothing read from a file, a folder or a path reaches an interpreter as a command (issue 34, part 1).

Each route gets a harmless payload: LAMMPS's `shell touch PWNED`, which would leave a file behind if
it ran. Paths with spaces, $, # and $(...) must work, read back as exactly the name given.
"""

import html
import json
import shutil
import tomllib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bedarmor.cli import main
from bedarmor.dem.engine import lammps_module, lammps_path
from bedarmor.dem.run import Outputs
from bedarmor.errors import InputError
from bedarmor.settings import to_toml, toml_comment

SPEC = '[study]\npreset = "tiny"\nspeeds = [0.08]\nseeds = [3]\n[dem]\nrestart_interval = 0.1\n'
AWKWARD = "a study $HOME #1 $(echo x) it's"  # a space, $, #, $(...), a single quote


@pytest.fixture(scope="module")
def awkward_study(tmp_path_factory):
    """A one-leg study sheared in a folder whose name LAMMPS would interpret unquoted."""
    root = tmp_path_factory.mktemp("routes")
    spec = root / "spec.toml"
    spec.write_text(SPEC)
    out = root / AWKWARD
    assert main(["dem", "study", str(spec), "--out", str(out), "--budget", "1s", "--quiet"]) == 0
    return spec, out


def payloads(pwned):
    """State files that would run `shell touch PWNED` if their file name reached LAMMPS."""
    command = f"shell touch {pwned}"
    return [
        {"step": 0, "file": f"shear-0000000000.restart\n{command}"},
        {"step": 0, "file": f"x & \n{command}"},
        {"step": f"0\n{command}", "file": "shear-0000000000.restart"},
        {"step": 0, "file": "shear-0000000000.restart", "extra": command},
        {"step": 0, "file": f"../../{command}"},
    ]


def test_a_folder_named_with_space_dollar_hash_and_quote_is_sheared_where_it_is_named(awkward_study):
    _, out = awkward_study
    scratch = out / "scratch" / "u_top_0.08-seed_3"
    restarts = list((scratch / "restart").glob("*.restart"))
    assert len(restarts) == 1 and (scratch / "bed.data").exists()
    assert Outputs(scratch, rank=1).latest_restart()[1] == restarts[0]
    assert (out / "runs" / "u_top_0.08-seed_3" / "legs.json").exists()


@pytest.mark.parametrize("case", range(5))
def test_an_edited_state_file_is_refused_on_resume_and_runs_nothing(awkward_study, tmp_path, capsys, case):
    _, out = awkward_study
    run = tmp_path / "run"
    shutil.copytree(out / "scratch" / "u_top_0.08-seed_3", run)
    pwned = tmp_path / "PWNED"
    (run / "state.json").write_text(json.dumps(payloads(pwned)[case]))
    command = ["dem", "run", str(run / "config.toml"), "--preset", "tiny", "--out", str(run)]
    assert main([*command, "--resume", "--quiet"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert not pwned.exists() and len(errors) == 1 and "cannot resume" in errors[0]


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"step": true, "file": "x"}', ""])
def test_a_torn_state_file_is_one_sentence(tmp_path, text):
    (tmp_path / "state.json").write_text(text)
    with pytest.raises(InputError, match="state file|whole step"):
        Outputs(tmp_path, rank=1).latest_restart()


def test_a_study_restored_from_an_edited_carry_runs_nothing(awkward_study, tmp_path, capsys):
    spec, out = awkward_study
    study = tmp_path / "study"
    shutil.copytree(out, study, ignore=shutil.ignore_patterns("scratch"))  # another machine: no scratch
    pwned = tmp_path / "PWNED"
    carry = study / "runs" / "u_top_0.08-seed_3" / "carry" / "state.json"
    carry.write_text(json.dumps(payloads(pwned)[0]))
    assert main(["dem", "study", str(spec), "--out", str(study), "--quiet"]) == 2
    assert not pwned.exists() and "cannot resume" in capsys.readouterr().err


def test_an_adopted_run_with_an_edited_carry_runs_nothing(awkward_study, tmp_path, capsys):
    spec, out = awkward_study
    kept = tmp_path / "kept"
    shutil.copytree(out / "runs" / "u_top_0.08-seed_3", kept, ignore=shutil.ignore_patterns("joined"))
    pwned = tmp_path / "PWNED"
    (kept / "carry" / "state.json").write_text(json.dumps(payloads(pwned)[1]))
    other = tmp_path / "other"
    codes = [
        main(["dem", "study", str(spec), "--out", str(other), "--adopt", str(kept), "--quiet"]),
        main(["dem", "study", str(spec), "--out", str(other), "--quiet"]),
    ]
    assert 2 in codes and not pwned.exists()
    assert "cannot resume" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["a\nshell touch PWNED", "a\rb", 'a"b', "a*b", "a%b", "caf\u00e9"])
def test_an_output_folder_lammps_cannot_be_given_is_refused_before_anything_is_made(tmp_path, name, capsys):
    out = tmp_path / name
    assert main(["dem", "run", "--preset", "tiny", "--out", str(out), "--quiet"]) == 2
    assert not out.exists() and not (tmp_path / "PWNED").exists()
    assert "cannot be given to LAMMPS" in capsys.readouterr().err


@pytest.mark.parametrize(
    "name", ["plain/name.data", "a b", "a$b", "a${b}", "a#b", "a$(v_b)", "x'y", "a&", "a;b", "a\\b", "`b`"]
)
def test_a_quoted_path_reads_back_in_lammps_as_exactly_that_name(tmp_path, name):
    lmp = lammps_module().lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    lmp.command("variable b string SUBSTITUTED")
    target = tmp_path / name
    target.parent.mkdir(parents=True, exist_ok=True)
    lmp.command(f"log {lammps_path(target)}")
    lmp.command("log none")
    lmp.close()
    assert target.exists() and not list(tmp_path.rglob("*SUBSTITUTED*"))
    assert (lammps_path(target) == str(target)) == (name == "plain/name.data")  # plain names stay bare


def test_toml_strings_and_comments_cannot_write_keys():
    evil = 'x.csv"\nratio = 1.0\n[solver]\nn_cells = 3\n#'
    text = to_toml({"model": {"phi0": evil, "S_r": 0.35}}) + toml_comment(f"note: {evil}")
    parsed = tomllib.loads(text)
    assert parsed == {"model": {"phi0": evil, "S_r": 0.35}}


def test_a_figure_name_is_escaped_in_report_html(tmp_path):
    import imageio.v3 as iio
    import numpy as np
    import pandas as pd

    from bedarmor.report.reproduce import write_html

    evil = "fig_x'><script>alert(1)<script>.png"
    iio.imwrite(tmp_path / evil, np.zeros((4, 4), np.uint8))
    table = pd.DataFrame(
        [{"id": "1", "claim": "c", "measured": "m", "paper": "p", "source": "s", "verdict": "yes", "why": ""}]
    )
    write_html(tmp_path, table, "tiny", 1.0)
    page = (tmp_path / "report.html").read_text()
    assert "<script>alert" not in page and html.escape(evil) in page


@pytest.mark.parametrize("values", [{"d_small": 3e-3, "d_large": 3e-3}, {"d_small": 4e-3, "d_large": 3e-3}])
def test_grain_diameters_that_do_not_make_a_bidisperse_bed_are_one_sentence(values):
    from bedarmor.dem.settings import dem_config

    with pytest.raises(InputError, match="d_small must be below d_large"):
        dem_config(values, preset_name="tiny")


def test_a_particle_twice_in_one_frame_is_one_sentence():
    import pandas as pd

    from bedarmor.measure.particles import particle_table

    rows = {"frame": [0, 0, 0], "t": 0.0, "x": [0.0, 1e-3, 2e-3], "z": 1e-3, "d": 3e-3, "species": "large"}
    particle_table(pd.DataFrame({**rows, "particle": [1, 2, 3]}))
    with pytest.raises(InputError, match="particle 2 appears twice in frame 0"):
        particle_table(pd.DataFrame({**rows, "particle": [1, 2, 2]}))


def test_one_writer_per_folder_and_a_killed_writer_leaves_no_stuck_lock(tmp_path, capsys):
    """Two `dem run` into one folder interleaved their output (issue 34 part 5): the second is refused
    in one sentence while the first holds the folder; once the first is killed the folder is free."""
    import signal
    import subprocess
    import sys
    import time

    folder = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", f"from bedarmor.fileio import one_writer\nwith one_writer({str(folder)!r}):\n"
         "    print('held', flush=True)\n    import time; time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert holder.stdout.readline().strip() == "held"
    try:
        assert main(["dem", "run", "--preset", "tiny", "--out", str(folder), "--quiet"]) == 2
        assert "being written by another bedarmor process" in capsys.readouterr().err
        assert not (folder / "config.toml").exists()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    from bedarmor.fileio import one_writer

    deadline = time.time() + 10
    with one_writer(folder):  # free again: the kernel dropped the killed process's lock
        assert time.time() < deadline


def test_a_half_written_restart_file_is_one_sentence_on_resume(awkward_study, tmp_path, capsys):
    """Issue 34 part 4: a restart file cut short ended in LAMMPS's own traceback."""
    _, out = awkward_study
    run = tmp_path / "run"
    shutil.copytree(out / "scratch" / "u_top_0.08-seed_3", run)
    restart = Outputs(run, rank=1).latest_restart()[1]
    restart.write_bytes(restart.read_bytes()[:5000])
    command = ["dem", "run", str(run / "config.toml"), "--preset", "tiny", "--out", str(run)]
    assert main([*command, "--resume", "--quiet"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1 and "cannot read the restart file" in errors[0] and "cut short" in errors[0]


def test_a_lammps_error_during_a_run_is_one_sentence_with_its_cause(tmp_path, capsys):
    """Issue 34 part 4: an in-range but extreme skin ended in LAMMPS's 'Neighbor list overflow' traceback."""
    config = tmp_path / "c.toml"
    config.write_text("[dem]\nshear_time = 0.02\noutput_interval = 0.01\nskin = 1.0\n")
    assert main(["dem", "run", str(config), "--preset", "tiny", "--out", str(tmp_path / "r"), "--quiet"]) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(errors) == 1 and "LAMMPS stopped the run" in errors[0] and "the skin is too large" in errors[0]
    assert "src/" not in errors[0] and "Traceback" not in errors[0]


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "ERROR on proc 0: Neighbor list overflow, boost it\nFor more see x",
            "Neighbor list overflow, boost it",
        ),
        (
            "ERROR: Lost atoms: original 600 current 66 (src/src/thermo.cpp:526)",
            "Lost atoms: original 600 current 66",
        ),
        ("something else", None),
    ],
)
def test_lammps_message_is_lammps_own_words_or_none(text, message):
    from bedarmor.dem.engine import lammps_message

    assert lammps_message(Exception(text)) == message


scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 10**7), st.floats(allow_nan=False), st.text(max_size=40)
)
json_values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=6,
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(state=st.dictionaries(st.sampled_from(["step", "file", "extra", "shell"]), json_values, max_size=3))
def test_a_state_file_of_any_json_names_the_runs_own_restart_or_is_refused(
    awkward_study, tmp_path_factory, state
):
    """Issue 34 part 8: whatever JSON a run's state.json holds (strings carrying a `shell` payload), it is
    refused in one sentence or names the run's own restart file of its step, so nothing else can
    reach LAMMPS on --resume."""
    _, out = awkward_study
    run = tmp_path_factory.mktemp("fuzz") / "run"
    shutil.copytree(out / "scratch" / "u_top_0.08-seed_3", run)
    state = {k: (f"{v}\nshell touch PWNED" if isinstance(v, str) else v) for k, v in state.items()}
    (run / "state.json").write_text(json.dumps(state))
    try:
        step, path = Outputs(run, rank=1).latest_restart()
    except InputError as err:
        assert "cannot resume" in str(err) or "state file" in str(err), err
        return
    assert path == run / "restart" / f"shear-{step:010d}.restart" and path.is_file()
