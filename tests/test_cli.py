"""The bedarmor command, end to end."""

import subprocess
import sys
from pathlib import Path

import pandas as pd
import xarray as xr

from bedarmor.cli import main

CONFIG = """[model]
beta_hat = 13.0
S_r = 0.35
ratio = 318
z_c_hat = 0.58
phi0 = 0.3333
[solver]
n_cells = 60
t_end = 100
n_out = 101
[scales]
H = 0.02325
L = 1.068
u_mean = 3.3e-3
"""


def test_model_run_then_analyze_armor(tmp_path):
    (tmp_path / "run.toml").write_text(CONFIG)
    assert main(["model", "run", str(tmp_path / "run.toml"), "-o", str(tmp_path / "phi.nc")]) == 0
    field = xr.load_dataset(tmp_path / "phi.nc")
    assert field["phi_l"].shape == (101, 60) and field["t"].attrs["units"] == "s"
    assert abs(float(field["t"][-1]) - 100 * 1.068 / 3.3e-3) < 1e-6
    assert main(["analyze", "armor", str(tmp_path / "phi.nc"), "-o", str(tmp_path / "m.csv")]) == 0
    metrics = pd.read_csv(tmp_path / "m.csv")
    assert metrics["thickness"].iloc[-1] > metrics["thickness"].iloc[5] > 0


def test_wrong_input_is_one_sentence_and_exit_status_2(tmp_path):
    (tmp_path / "bad.toml").write_text(CONFIG.replace("z_c_hat = 0.58", "z_c_hat = 1.5"))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "bedarmor.cli",
            "model",
            "run",
            str(tmp_path / "bad.toml"),
            "-o",
            str(tmp_path / "x.nc"),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert "z_c_hat" in done.stderr and "[0, 1]" in done.stderr


def test_the_command_exits_fast_with_its_output_whole(tmp_path):
    """`bedarmor` skips the interpreter's teardown (cli.run): the file it wrote and its stdout are
    whole, the status is main's, and a command that loaded no MPI or cluster module exits this way."""
    (tmp_path / "run.toml").write_text(CONFIG)
    command = [sys.executable, "-m", "bedarmor.cli", "model", "run", str(tmp_path / "run.toml")]
    done = subprocess.run([*command, "-o", str(tmp_path / "phi.nc")], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.startswith("wrote ") and done.stdout.endswith("cells\n")
    assert xr.load_dataset(tmp_path / "phi.nc")["phi_l"].shape == (101, 60)
    probe = "import sys, bedarmor.cli as c; sys.argv = ['bedarmor', 'scale']; c.run(); print('after')"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0 and "t_adv" in done.stdout and "after" not in done.stdout


def test_model_run_writes_what_xarray_would_without_importing_it(tmp_path):
    """`model run` writes its NetCDF with netCDF4 (fileio.write_netcdf) so that it answers at once; the
    file reads back identical to the API's field written by xarray, for a plain and for a calibrated
    config (DepthProfile attributes), and the command never imports xarray, pandas or dask."""
    from bedarmor.continuum.model import run
    from bedarmor.continuum.settings import load_config

    (tmp_path / "run.toml").write_text(CONFIG)
    calibrated = str(Path(__file__).parents[1] / "docs/dem_column/u_top_0.05/joined/model_calibrated.toml")
    for config in (str(tmp_path / "run.toml"), calibrated):
        assert main(["model", "run", config, "-o", str(tmp_path / "cli.nc")]) == 0
        run(load_config(config)).to_netcdf(tmp_path / "xarray.nc")
        with xr.open_dataset(tmp_path / "cli.nc") as a, xr.open_dataset(tmp_path / "xarray.nc") as b:
            assert a.identical(b) and a["phi_l"].encoding["contiguous"]
            assert a["phi_l"].encoding["coordinates"] == "t_hat z_hat"
    probe = (
        "import sys; from bedarmor.cli import main; "
        f"main(['model', 'run', {str(tmp_path / 'run.toml')!r}, '-o', {str(tmp_path / 'p.nc')!r}]); "
        "print(sorted(m for m in ('xarray', 'pandas', 'dask') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip().endswith("[]")
    assert not list(tmp_path.glob(".*.partial"))


def test_scale_prints_the_field_estimate(capsys):
    assert main(["scale"]) == 0
    assert "t_adv = 3000 s" in capsys.readouterr().out


def test_every_command_has_working_help(capsys):
    import pytest

    commands = [
        [],
        ["model", "run"],
        ["model", "fit"],
        ["model", "calibrate"],
        ["analyze", "concentration"],
        ["analyze", "armor"],
        ["analyze", "kinematics"],
        ["dem", "run"],
        ["dem", "deck"],
        ["dem", "read-dumps"],
        ["images", "render"],
        ["images", "detect"],
        ["images", "track"],
        ["images", "velocity"],
        ["images", "overlay"],
        ["reproduce"],
        ["scale"],
    ]
    for command in commands:
        with pytest.raises(SystemExit) as done:
            main([*command, "--help"])
        assert done.value.code == 0, command
        assert "usage: bedarmor" in capsys.readouterr().out


def test_dem_run_help_lists_every_dem_key_with_its_default(capsys):
    import pytest

    from bedarmor.dem.settings import DEM_KEYS

    with pytest.raises(SystemExit):
        main(["dem", "run", "--help"])
    text = capsys.readouterr().out
    assert all(f"    {name}: " in text for name in DEM_KEYS)
    assert "deposit: " in text and "(default grow)" in text
