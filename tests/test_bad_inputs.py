"""Every bad input gets one sentence on stderr and exit status 2, never a traceback (issue 10, part 4).

The cases named in the issue one by one, then a fuzz: random config files and random particle
tables through the CLI, which must answer 0 or 2.
"""

import contextlib
import io
import json
import math
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tifffile
import xarray as xr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bedarmor.cli import main
from bedarmor.errors import InputError
from bedarmor.imaging.frames import grey_frame

GOOD_MODEL = (
    "[model]\nbeta_hat = 13.0\nS_r = 0.35\nratio = 318\nz_c_hat = 0.58\nphi0 = 0.3333\n"
    "[solver]\nn_cells = 20\nt_end = 1\nn_out = 5\n"
)


def run(argv):
    """(exit status, stderr) of the CLI; SystemExit from argparse counts as its code."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exit_:
            code = exit_.code
    return code, err.getvalue()


def assert_one_sentence(code, err):
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if line.startswith("bedarmor")]
    assert lines, err


def particles(tmp_path, **changes):
    table = pd.DataFrame(
        {
            "frame": [0, 0, 1, 1],
            "t": [0.0, 0.0, 0.1, 0.1],
            "x": [0.001, 0.004, 0.001, 0.004],
            "z": [0.002, 0.003, 0.002, 0.0031],
            "d": [1.5e-3, 3e-3, 1.5e-3, 3e-3],
            "species": ["small", "large", "small", "large"],
            "particle": [1, 2, 1, 2],
        }
    )
    for column, value in changes.items():
        table[column] = value
    path = tmp_path / "p.parquet"
    table.to_parquet(path)
    return path


def test_a_config_path_that_is_a_folder(tmp_path):
    assert_one_sentence(*run(["model", "run", tmp_path, "-o", tmp_path / "x.nc"]))


def test_an_unreadable_config(tmp_path):
    path = tmp_path / "c.toml"
    path.write_bytes(b"\xff\xfe\x00binary")  # not text (root can read any file, so no chmod test)
    code, err = run(["model", "run", path, "-o", tmp_path / "x.nc"])
    assert_one_sentence(code, err)
    assert "could not be read" in err


def test_a_model_section_that_is_not_a_table(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("model = 3\n[solver]\nt_end = 1\n")
    code, err = run(["model", "run", path, "-o", tmp_path / "x.nc"])
    assert_one_sentence(code, err)
    assert "[model] must be a table" in err


def test_log_spacing_with_t_first_after_t_end(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(GOOD_MODEL.replace("n_out = 5", 'n_out = 5\nspacing = "log"\nt_first = 2.0'))
    assert_one_sentence(*run(["model", "run", path, "-o", tmp_path / "x.nc"]))


def test_max_lag_zero(tmp_path):
    assert_one_sentence(
        *run(["analyze", "kinematics", particles(tmp_path), "-o", tmp_path / "k", "--max-lag", "0"])
    )


@pytest.mark.parametrize("window", [("0.1", "0.0"), ("5", "6")])
def test_an_msd_window_backwards_or_outside_the_record(tmp_path, window):
    argv = ["analyze", "kinematics", particles(tmp_path), "-o", tmp_path / "k", "--msd-window", *window]
    code, err = run(argv)
    assert_one_sentence(code, err)
    assert "MSD window" in err


@pytest.mark.parametrize(
    "pixels, words",
    [
        (np.where(np.eye(80, 120) > 0, np.nan, 100.0).astype(np.float32), "NaN or infinite pixels"),
        (np.full((80, 120), -5.0, np.float32), "negative pixels (down to -5)"),
        (np.full((80, 120), 1 + 1j, np.complex64), "complex numbers"),
    ],
    ids=["nan", "negative", "complex"],
)
def test_a_frame_that_is_not_brightness_is_one_sentence(tmp_path, pixels, words):
    tifffile.imwrite(tmp_path / "f.tif", pixels)
    code, err = run(
        ["images", "detect", tmp_path / "f.tif", "--px-per-mm", "5", "-o", tmp_path / "d.parquet"]
    )
    assert_one_sentence(code, err)
    assert words in err


def test_planar_and_interleaved_colour_frames_read_as_the_same_grey():
    grey = np.arange(80 * 120, dtype=np.float32).reshape(80, 120) % 251
    colour = np.stack([grey, grey + 3, grey - 3 + 6], axis=-1)  # mean grey + 2
    np.testing.assert_allclose(grey_frame(colour), grey + 2, rtol=1e-6)
    np.testing.assert_allclose(grey_frame(np.moveaxis(colour, -1, 0)), grey + 2, rtol=1e-6)


def test_detect_chunk_zero(tmp_path):
    frame = tmp_path / "f.tif"
    frame.write_bytes(b"")
    assert_one_sentence(
        *run(
            [
                "images",
                "detect",
                frame,
                "--px-per-mm",
                20,
                "--bottom-row",
                100,
                "--fps",
                24,
                "-o",
                tmp_path / "d.parquet",
                "--chunk",
                0,
            ]
        )
    )


def test_detect_with_the_large_grains_smaller_than_the_small(tmp_path):
    frame = tmp_path / "f.tif"
    tifffile.imwrite(frame, np.ones((200, 200), np.float32))
    code, err = run(
        ["images", "detect", frame, "--px-per-mm", 20, "-o", tmp_path / "d.parquet"]
        + ["--d-small", 3e-3, "--d-large", 1.5e-3]
    )
    assert_one_sentence(code, err)
    assert "0 < d_small < d_large" in err


def test_render_negative_thickness(tmp_path):
    assert_one_sentence(
        *run(
            [
                "images",
                "render",
                particles(tmp_path),
                "-o",
                tmp_path / "r",
                "--y0",
                0.0,
                "--px-per-mm",
                20,
                "--bottom-row",
                100,
                "--thickness",
                -1e-3,
            ]
        )
    )


def detections(tmp_path, calibration=True):
    table = pd.read_parquet(particles(tmp_path)).assign(
        column=[20.0, 80.0, 21.0, 81.0], row=[60.0, 40.0, 60.0, 39.0]
    )
    if calibration:
        table.attrs = {"calibration": '{"px_per_mm": 20.0, "bottom_row": 100.0, "x0": 0.0}'}
    path = tmp_path / "det.parquet"
    table.to_parquet(path)
    return path


@pytest.mark.parametrize("profile", [None, "depth,speed\n0.001,0.002\n"], ids=["missing", "wrong-columns"])
def test_track_with_a_bad_profile(tmp_path, profile):
    if profile is not None:
        (tmp_path / "u.csv").write_text(profile)
    command = [
        "images",
        "track",
        detections(tmp_path),
        "-o",
        tmp_path / "t.parquet",
        "--profile",
        tmp_path / "u.csv",
    ]
    assert_one_sentence(*run(command))


def test_track_with_a_profile_but_detections_without_calibration(tmp_path):
    (tmp_path / "u.csv").write_text("z,u_x\n0.001,0.002\n0.002,0.004\n")
    code, err = run(
        [
            "images",
            "track",
            detections(tmp_path, calibration=False),
            "-o",
            tmp_path / "t.parquet",
            "--profile",
            tmp_path / "u.csv",
        ]
    )
    assert_one_sentence(code, err)
    assert "calibration" in err


def field_file(tmp_path, z, attrs=None):
    phi = np.tile(np.linspace(0.2, 1.0, z.size), (4, 1))
    field = xr.Dataset({"phi_l": (("t", "z"), phi)}, coords={"t": np.arange(4.0), "z": z}, attrs=attrs or {})
    path = tmp_path / "f.nc"
    field.to_netcdf(path)
    return path


def test_a_field_whose_z_runs_downward_gives_the_same_metrics(tmp_path):
    z = np.linspace(0.0, 0.02, 40)
    up = field_file(tmp_path, z, {"z_s": 0.02})
    assert run(["analyze", "armor", up, "-o", tmp_path / "up.csv"])[0] == 0
    down = tmp_path / "down.nc"
    xr.load_dataset(up).isel(z=slice(None, None, -1)).to_netcdf(down)
    assert run(["analyze", "armor", down, "-o", tmp_path / "down.csv"])[0] == 0
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "up.csv"), pd.read_csv(tmp_path / "down.csv"))


def test_a_surface_below_the_grid(tmp_path):
    z = np.linspace(0.01, 0.02, 20)
    assert_one_sentence(
        *run(["analyze", "armor", field_file(tmp_path, z), "-o", tmp_path / "m.csv", "--z-s", 0.005])
    )


def test_a_field_under_other_names_is_told_what_it_has(tmp_path):
    path = tmp_path / "other.nc"
    xr.Dataset({"phi": (("time", "z"), np.full((3, 4), 0.3))}, coords={"time": [0.0, 1, 2]}).to_netcdf(path)
    code, err = run(["analyze", "armor", path, "-o", tmp_path / "m.csv"])
    assert_one_sentence(code, err)
    assert "needs a variable phi_l(t, z); it has phi(time, z)" in err


@pytest.mark.parametrize(
    "attrs, words",
    [
        ({"z_s": "abc"}, "attribute z_s must be one number"),
        ({"z_s": np.array([0.01, 0.02])}, "attribute z_s must be one number"),
        ({"z_s": 0.02, "packing_saturated": "0.6"}, "attribute packing_saturated must be one number"),
    ],
    ids=["text", "list", "text-packing"],
)
def test_a_field_attribute_that_is_not_a_number_is_one_sentence(tmp_path, attrs, words):
    code, err = run(
        [
            "analyze",
            "armor",
            field_file(tmp_path, np.linspace(0.0, 0.02, 40), attrs),
            "-o",
            tmp_path / "m.csv",
        ]
    )
    assert_one_sentence(code, err)
    assert words in err


@pytest.mark.parametrize("packing", [0.0, np.nan, -0.5], ids=["zero", "nan", "negative"])
def test_a_packing_that_cannot_weigh_the_armor_is_one_sentence(tmp_path, packing):
    path = field_file(tmp_path, np.linspace(0.0, 0.02, 40), {"z_s": 0.02})
    field = xr.load_dataset(path)
    field["packing"] = (("t", "z"), np.full(field["phi_l"].shape, packing))
    field.to_netcdf(tmp_path / "p.nc")
    code, err = run(["analyze", "armor", tmp_path / "p.nc", "-o", tmp_path / "m.csv"])
    assert_one_sentence(code, err)
    assert "its packing must be finite, at least 0 and not all 0" in err


def test_a_packing_weighs_the_solid_thickness_in_proportion(tmp_path):
    path = field_file(tmp_path, np.linspace(0.0, 0.02, 40), {"z_s": 0.02, "packing_saturated": 0.6})
    field = xr.load_dataset(path)
    thickness = {}
    for packing in (0.6, 0.3):  # saturated, then half of it: the same phi_l fills half the height
        field["packing"] = (("t", "z"), np.full(field["phi_l"].shape, packing))
        field.to_netcdf(tmp_path / "p.nc")
        assert run(["analyze", "armor", tmp_path / "p.nc", "-o", tmp_path / "m.csv"])[0] == 0
        thickness[packing] = pd.read_csv(tmp_path / "m.csv")["thickness_solid"].iloc[-1]
    assert thickness[0.6] > 0 and thickness[0.3] == pytest.approx(0.5 * thickness[0.6], rel=1e-9)


def test_a_field_file_that_is_not_netcdf(tmp_path):
    path = tmp_path / "f.nc"
    path.write_text("not netcdf")
    assert_one_sentence(*run(["analyze", "armor", path, "-o", tmp_path / "m.csv"]))


def test_reproduce_into_a_file(tmp_path):
    path = tmp_path / "out"
    path.write_text("x")
    assert_one_sentence(*run(["reproduce", "--out", path, "--scale", "tiny", "--quiet"]))


def test_kinematics_with_too_few_tracks_for_any_depth_bin_says_so(tmp_path):
    code, err = run(["analyze", "kinematics", particles(tmp_path), "-o", tmp_path / "k", "--z-s", 0.004])
    assert code in (0, 2) and "Traceback" not in err


numbers = st.one_of(
    st.integers(-10, 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
    st.booleans(),
    st.lists(st.integers(), max_size=2),
)
keys = st.sampled_from(
    [
        "beta_hat",
        "beta",
        "S_r",
        "D_r",
        "ratio",
        "z_c_hat",
        "D_creep",
        "phi0",
        "colour",
        "n_cells",
        "t_end",
        "n_out",
        "spacing",
        "t_first",
        "rtol",
        "atol",
        "H",
        "L",
        "u_mean",
    ]
)


def toml_value(value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            "nan"
            if math.isnan(value)
            else ("inf" if value > 0 else "-inf")
            if math.isinf(value)
            else repr(value)
        )
    if isinstance(value, str):
        return '"' + value.replace("\\", "").replace('"', "") + '"'
    if isinstance(value, list):
        return "[" + ", ".join(map(str, value)) + "]"
    return str(value)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    tables=st.dictionaries(
        st.sampled_from(["model", "solver", "scales", "extra"]),
        st.dictionaries(keys, numbers, max_size=6),
        max_size=3,
    )
)
def test_fuzzed_model_configs_exit_0_or_2(tmp_path, tables):
    text = "\n".join(
        f"[{name}]\n" + "\n".join(f"{k} = {toml_value(v)}" for k, v in table.items())
        for name, table in tables.items()
    )
    path = tmp_path / "fuzz.toml"
    path.write_text(text + "\n")
    code, err = run(["model", "run", path, "-o", tmp_path / "fuzz.nc"])
    assert code in (0, 2) and "Traceback" not in err, (text, err)


columns = st.sampled_from(["frame", "t", "x", "z", "d", "species", "particle", "y", "driven"])
cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.integers(-3, 3),
    st.sampled_from(["small", "large", "medium", None]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    data=st.dictionaries(columns, st.lists(cells, min_size=0, max_size=6), max_size=8),
    command=st.sampled_from(["concentration", "kinematics"]),
)
def test_fuzzed_particle_tables_exit_0_or_2(tmp_path, data, command):
    n = min((len(v) for v in data.values()), default=0)
    table = pd.DataFrame({k: pd.Series(v[:n], dtype=object) for k, v in data.items()})
    path = tmp_path / "fuzz.csv"
    table.to_csv(path, index=False)
    code, err = run(
        ["analyze", command, path, "-o", tmp_path / ("fuzz.nc" if command == "concentration" else "k")]
    )
    assert code in (0, 2) and "Traceback" not in err, (table, err)


def test_a_new_threshold_replaces_the_recorded_one_in_the_cut_correction(tmp_path):
    """`analyze concentration --threshold` on image detections corrects for the threshold it applies,
    and skips the correction (saying so) below d_s, where it does not hold (one small grain cut to 1 mm,
    so that 1.4e-3 still splits the table: a threshold that puts every grain in one species is refused)."""
    path = particles(tmp_path, d=[1.0e-3, 3e-3, 1.5e-3, 3e-3])
    table = pd.read_parquet(path)
    table.attrs = {"source": "images", "species_threshold": 1.56e-3}
    table.to_parquet(path)
    modes = {}
    for threshold in (None, 1.6e-3, 1.4e-3):
        extra = [] if threshold is None else ["--threshold", threshold]
        code, err = run(["analyze", "concentration", path, "-o", tmp_path / "f.nc", *extra])
        assert code == 0, err
        modes[threshold] = (xr.load_dataset(tmp_path / "f.nc").attrs["mode"], err)
    assert "cut-corrected for threshold 0.00156" in modes[None][0]
    assert "cut-corrected for threshold 0.0016" in modes[1.6e-3][0]
    assert "cut-corrected" not in modes[1.4e-3][0] and "below d_s" in modes[1.4e-3][1]


# Issue 23, part 3: every subcommand's file inputs and output paths, malformed at random.
MALFORMED = ("missing", "empty", "garbage", "text", "folder", "png", "csv-words")


def malformed_file(tmp_path, kind, suffix):
    """A path of the given malformed kind, named with the suffix the command expects."""
    path = tmp_path / f"in-{kind}{suffix}"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "garbage":
        path.write_bytes(bytes(range(256)) * 3)
    elif kind == "text":
        path.write_text("this is not the file you are looking for\n")
    elif kind == "folder":
        path.mkdir(exist_ok=True)
    elif kind == "png":
        tifffile.imwrite(path.with_suffix(".tif"), np.zeros((4, 4), np.uint16))
        path.write_bytes(path.with_suffix(".tif").read_bytes()[:40])  # a truncated image
    elif kind == "csv-words":
        path.write_text("a,b,c\nx,y,z\n")
    return path


def commands(inp, out):
    """Every subcommand that reads a file, its input slot filled with `inp`, its output with `out`."""
    return {
        "model run": ["model", "run", inp, "-o", out],
        "model fit": ["model", "fit", inp, inp, "--quantity", "z_i"],
        "model calibrate": ["model", "calibrate", inp, "-o", out],
        "analyze armor": ["analyze", "armor", inp, "-o", out],
        "analyze concentration": ["analyze", "concentration", inp, "-o", out],
        "analyze kinematics": ["analyze", "kinematics", inp, "-o", out],
        "images detect": ["images", "detect", inp, "--px-per-mm", "20", "-o", out],
        "images track": ["images", "track", inp, "-o", out],
        "images render": [
            "images",
            "render",
            inp,
            "-o",
            out,
            "--y0",
            "0.01",
            "--px-per-mm",
            "20",
            "--bottom-row",
            "5",
        ],
        "images overlay": ["images", "overlay", inp, "--detections", inp, "-o", out],
        "dem read-dumps": ["dem", "read-dumps", inp, "-o", out],
        "dem deck": ["dem", "deck", inp, "-o", out],
        "dem run": ["dem", "run", inp, "--out", out],
        "dem study": ["dem", "study", inp, "--out", out],
        "dem measure": ["dem", "measure", inp],
        "experiment": ["experiment", inp, "--px-per-mm", "20", "-o", out],
    }


SUFFIX = {
    "model run": ".toml",
    "model fit": ".toml",
    "dem deck": ".toml",
    "dem run": ".toml",
    "dem study": ".toml",
}


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    command=st.sampled_from(sorted(commands("i", "o"))),
    kind=st.sampled_from(MALFORMED),
    suffix=st.sampled_from([".csv", ".parquet", ".nc", ".png", ".tif", ".toml", ""]),
)
def test_every_subcommand_answers_malformed_files_in_one_sentence(tmp_path, command, kind, suffix):
    inp = malformed_file(tmp_path, kind, SUFFIX.get(command, suffix))
    code, err = run(commands(inp, tmp_path / "out-result")[command])
    assert code == 2 and "Traceback" not in err, (command, kind, suffix, err)
    assert err.strip().splitlines()[-1].startswith(("bedarmor", "usage:")), err


@pytest.mark.parametrize("where", ["folder", "under-a-file", "existing-file-for-a-folder", "missing-folder"])
def test_an_output_path_that_cannot_be_written_is_one_sentence(tmp_path, where):
    config = tmp_path / "run.toml"
    config.write_text(GOOD_MODEL)
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    target = {
        "folder": tmp_path,  # an existing folder where a file is to go
        "under-a-file": blocker / "phi.nc",  # a parent that is a file
        "existing-file-for-a-folder": blocker,
        "missing-folder": tmp_path / "nope" / "phi.nc",  # outputs never create folders
    }[where]
    argv = (
        ["model", "run", config, "-o", target]
        if where != "existing-file-for-a-folder"
        else ["analyze", "kinematics", particles(tmp_path), "-o", target]
    )
    code, err = run(argv)
    assert_one_sentence(code, err)
    if where != "existing-file-for-a-folder":  # model run names the path given, never a partial file
        named = {"under-a-file": blocker, "missing-folder": tmp_path / "nope"}.get(where, target)
        assert str(named) in err and ".partial" not in err


@pytest.mark.parametrize(
    "text, words",
    [
        ("", "could not be read"),
        ("t,z_i\n0,0.01\n1,x\n", "not a number"),
        ("t,z_i\n1,0.01\n0,0.02\n", "must increase"),
        ("t,thickness\n0,0.01\n", "needs columns 't' and 'z_i'"),
    ],
    ids=["empty", "text", "backwards", "no column"],
)
def test_model_fit_on_a_bad_series_is_one_sentence(tmp_path, text, words):
    """Issue 34: an empty series file or a non-numeric value ended in a traceback."""
    (tmp_path / "run.toml").write_text(GOOD_MODEL)
    (tmp_path / "s.csv").write_text(text)
    code, err = run(["model", "fit", tmp_path / "run.toml", tmp_path / "s.csv", "--quantity", "z_i"])
    assert_one_sentence(code, err)
    assert words in err


def test_a_truncated_tiff_stack_is_one_sentence_not_one_frame_read(tmp_path):
    """Issue 34: a stack cut short was read as its first page, exit 0."""
    stack = tmp_path / "stack.tif"
    tifffile.imwrite(stack, (np.random.default_rng(0).random((5, 64, 64)) * 255).astype(np.uint8))
    cut = tmp_path / "cut.tif"
    cut.write_bytes(stack.read_bytes()[: stack.stat().st_size // 2])
    code, err = run(["images", "detect", cut, "--px-per-mm", 20, "-o", tmp_path / "d.parquet"])
    assert_one_sentence(code, err)
    assert "truncated or damaged after 1 page" in err


def test_frames_of_two_sizes_in_one_call_are_refused(tmp_path):
    """Issue 34: z is counted in rows from the bottom, so a shorter frame put grains millimetres off."""
    import imageio.v3 as iio

    rng = np.random.default_rng(1)
    iio.imwrite(tmp_path / "a.png", (rng.random((64, 64)) * 255).astype(np.uint8))
    iio.imwrite(tmp_path / "b.png", (rng.random((60, 64)) * 255).astype(np.uint8))
    frames = [tmp_path / "a.png", tmp_path / "b.png"]
    code, err = run(["images", "detect", *frames, "--px-per-mm", 20, "-o", tmp_path / "d.parquet"])
    assert code == 2 and "frame is 64 x 60 px, the record's first 64 x 64 px" in err


@pytest.mark.parametrize(
    "text, words",
    [
        ("z_hat,phi\n0.0,0.3\n0.5,high\n1.0,0.3\n", "finite number"),
        ("z_hat,phi\n1.0,0.3\n0.5,0.3\n0.0,0.3\n", "increase strictly"),
        ("z_hat,phi\n0.0,0.3\n0.5,1.3\n1.0,0.3\n", "must lie in"),
    ],
    ids=["text", "decreasing z", "out of range"],
)
def test_a_bad_initial_profile_csv_is_one_sentence(tmp_path, text, words):
    """Issue 34: a text cell gave a NaN field; decreasing z gave phi_l up to 80."""
    (tmp_path / "phi0.csv").write_text(text)
    (tmp_path / "run.toml").write_text(GOOD_MODEL.replace("phi0 = 0.3333", 'phi0 = "phi0.csv"'))
    code, err = run(["model", "run", tmp_path / "run.toml", "-o", tmp_path / "out.nc"])
    assert_one_sentence(code, err)
    assert words in err


@pytest.mark.parametrize(
    "command, text, words",
    [
        ("model", GOOD_MODEL.replace("n_cells = 20", "n_cells = nan"), "must be a finite number"),
        ("model", GOOD_MODEL.replace("n_cells = 20", "n_cells = inf"), "must be a finite number"),
        ("dem", "[dem]\nseed = nan\n", "must be a finite number"),
        ("dem", "[[dem]]\nu_top = 0.05\n", "must be one table"),
    ],
    ids=["nan cells", "inf cells", "nan seed", "array of tables"],
)
def test_nan_inf_and_table_arrays_in_configs_are_one_sentence(tmp_path, command, text, words):
    """Issue 34 part 4: these ended in ValueError or OverflowError tracebacks."""
    (tmp_path / "c.toml").write_text(text)
    argv = (
        ["model", "run", tmp_path / "c.toml", "-o", tmp_path / "o.nc"]
        if command == "model"
        else ["dem", "deck", tmp_path / "c.toml", "--preset", "tiny", "-o", tmp_path / "deck"]
    )
    code, err = run(argv)
    assert_one_sentence(code, err)
    assert words in err


def test_a_bin_height_that_would_fill_the_memory_is_one_sentence(tmp_path):
    """Issue 34 part 4: --dz 1e-9 ended in MemoryError."""
    code, err = run(
        ["analyze", "concentration", particles(tmp_path), "-o", tmp_path / "f.nc", "--dz", "1e-9"]
    )
    assert_one_sentence(code, err)
    assert "at most 100000 bins" in err


def test_a_bin_height_over_the_bed_is_one_sentence_that_says_how_small(tmp_path):
    code, err = run(["analyze", "concentration", particles(tmp_path), "-o", tmp_path / "f.nc", "--dz", "10"])
    assert_one_sentence(code, err)
    assert "gives one bin" in err and "at least two bins" in err


@pytest.mark.parametrize("verb", ["detect", "velocity"])
@pytest.mark.parametrize("side", [1, 3, 29])
def test_a_frame_smaller_than_one_large_grain_is_one_sentence(tmp_path, verb, side):
    """Issue 34: a 1 x 1 image ended in a numpy traceback (a zero-size reduction) with exit 1."""
    tifffile.imwrite(tmp_path / "f.tif", np.full((2, side, side), 200, np.uint8))
    code, err = run(["images", verb, tmp_path / "f.tif", "--px-per-mm", 10, "-o", tmp_path / "out"])
    assert_one_sentence(code, err)
    assert "px, too small to hold one large grain (30 px across" in err


def test_a_frame_that_holds_one_large_grain_is_measured(tmp_path):
    """The smallest frame allowed (one large grain across) is detected, not refused."""
    n = 30
    y, x = np.mgrid[:n, :n]
    image = np.where((y - n / 2) ** 2 + (x - n / 2) ** 2 < 14**2, 60, 200).astype(np.uint8)
    tifffile.imwrite(tmp_path / "f.tif", np.stack([image, image]))
    code, err = run(["images", "detect", tmp_path / "f.tif", "--px-per-mm", 10, "-o", tmp_path / "d.parquet"])
    assert code == 0, err
    assert len(pd.read_parquet(tmp_path / "d.parquet")) >= 2


def dump_text(rows, count=None, columns="id type radius xu y z vx vz"):
    """A LAMMPS text dump as the deck writes it (dump custom), with `rows` (lists of values)."""
    head = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(len(rows) if count is None else count)]
    head += ["ITEM: BOX BOUNDS pp pp fm", "0 0.01", "0 0.01", "0 0.02", f"ITEM: ATOMS {columns}"]
    return "\n".join(head + [" ".join(map(str, row)) for row in rows]) + "\n"


GOOD_ROWS = [[1, 1, 0.00075, 0.001, 0.002, 0.003, 0.0, 0.0], [2, 2, 0.0015, 0.004, 0.005, 0.006, 0.1, 0.0]]


@pytest.fixture
def deck_folder(tmp_path):
    (tmp_path / "deck.toml").write_text("[dem]\nshear_time = 0.04\noutput_interval = 0.02\n")
    assert (
        main(["dem", "deck", str(tmp_path / "deck.toml"), "--preset", "tiny", "-o", str(tmp_path / "deck")])
        == 0
    )
    return tmp_path / "deck"


def test_read_dumps_reads_the_deck_dump_numbers(deck_folder):
    """Two frames of hand-written dumps come back with diameters twice the radii, as numbers."""
    from bedarmor.dem.run import read_dumps

    for step in (0, 2000):  # output_interval 0.02 s at the tiny preset's dt 1e-5 s
        (deck_folder / "dumps" / f"frame.{step}.dump").write_text(dump_text(GOOD_ROWS))
    table = read_dumps(deck_folder)
    assert sorted(table["frame"].unique()) == [0, 1]
    assert np.allclose(table.loc[table["frame"] == 0, "d"], [0.0015, 0.003])


@pytest.mark.parametrize(
    "name, text, words",
    [
        ("frame.0.dump", dump_text([[1, 1, "0.00075x", 0, 0, 0, 0, 0]]), "not a number"),
        ("frame.0.dump", dump_text([[1, 1, "nan", 0, 0, 0, 0, 0]]), "not finite"),
        ("frame.0.dump", dump_text(GOOD_ROWS, count=5), "says 5 atoms but holds 2 rows"),
        ("frame.0.dump", dump_text(GOOD_ROWS, columns="id type x y z vx vy vz"), "holds columns id type x"),
        ("frame.0.dump", "not a dump\n", "is not a LAMMPS text dump"),
        ("frame.1.2.dump", dump_text(GOOD_ROWS), "is not named frame.STEP.dump"),
        ("frame.x.dump", dump_text(GOOD_ROWS), "is not named frame.STEP.dump"),
    ],
    ids=["text radius", "nan", "cut short", "other columns", "not a dump", "two dots", "no step"],
)
def test_a_bad_dump_is_one_sentence(deck_folder, name, text, words):
    """Issue 34: text radii were concatenated as strings; a name with two dots ended in a traceback."""
    (deck_folder / "dumps" / name).write_text(text)
    code, err = run(["dem", "read-dumps", deck_folder, "-o", deck_folder / "t.parquet"])
    assert_one_sentence(code, err)
    assert words in err


# Issue 34 part 8: the property-based file tests cover every case class of the issue: fields outside
# [0, 1] or with NaN, tops anywhere, series with text, NaN, repeats or backwards times, profile CSVs,
# and state files of any JSON (no payload can run).
phi_cells = st.one_of(st.floats(-0.5, 1.5), st.just(float("nan")), st.just(float("inf")), st.floats(0, 1))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    phi=st.lists(st.lists(phi_cells, min_size=4, max_size=4), min_size=2, max_size=5),
    z_s=st.one_of(st.none(), st.floats(-0.01, 0.03)),
    downward=st.booleans(),
)
def test_fuzzed_fields_give_a_bounded_armor_or_one_sentence(tmp_path, phi, z_s, downward):
    """analyze armor on any phi_l(t, z) and any top: exit 2 in one sentence, or a thickness that is
    finite, >= 0 and no more than the field's height below its top."""
    z = np.array([0.0025, 0.0075, 0.0125, 0.0175])[:: -1 if downward else 1]
    field = xr.Dataset(
        {"phi_l": (("t", "z"), np.array(phi, float))}, coords={"t": np.arange(len(phi)), "z": z}
    )
    field.to_netcdf(tmp_path / "f.nc")
    argv = ["analyze", "armor", tmp_path / "f.nc", "-o", tmp_path / "a.csv"]
    code, err = run(argv + ([] if z_s is None else ["--z-s", repr(z_s)]))
    assert code in (0, 2) and "Traceback" not in err, (phi, z_s, err)
    if code == 0:
        thickness = pd.read_csv(tmp_path / "a.csv")["thickness"].to_numpy(float)
        top = 0.02 if z_s is None else z_s
        assert np.all(np.isfinite(thickness) & (thickness >= 0) & (thickness <= top + 1e-12)), thickness


series_cells = st.one_of(st.floats(-1, 100), st.just(float("nan")), st.sampled_from(["x", "", "1e-3"]))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    rows=st.lists(st.tuples(series_cells, series_cells), min_size=0, max_size=12),
    command=st.sampled_from(["stages", "score", "fit"]),
)
def test_fuzzed_armor_series_exit_0_or_2(tmp_path, rows, command):
    """analyze stages, model score and model fit on series with text, NaN, negative, repeated or
    backwards times: a result or one sentence, never a traceback."""
    text = "t,thickness,z_i\n" + "".join(f"{t},{h},{h}\n" for t, h in rows)
    (tmp_path / "s.csv").write_text(text)
    (tmp_path / "run.toml").write_text(GOOD_MODEL)
    argv = {
        "stages": ["analyze", "stages", tmp_path / "s.csv", "-o", tmp_path / "o.json"],
        "score": ["model", "score", tmp_path / "s.csv", tmp_path / "s.csv", "-o", tmp_path / "o.json"],
        "fit": ["model", "fit", tmp_path / "run.toml", tmp_path / "s.csv", "--quantity", "z_i"],
    }[command]
    code, err = run(argv)
    assert code in (0, 2) and "Traceback" not in err, (text, err)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(st.tuples(series_cells, series_cells), min_size=0, max_size=8))
def test_fuzzed_initial_profiles_give_a_bounded_field_or_one_sentence(tmp_path, rows):
    """model run with any phi0 profile CSV: one sentence, or a field inside [0, 1] that keeps its
    large-grain content."""
    (tmp_path / "phi0.csv").write_text("z_hat,phi\n" + "".join(f"{z},{p}\n" for z, p in rows))
    (tmp_path / "run.toml").write_text(GOOD_MODEL.replace("phi0 = 0.3333", 'phi0 = "phi0.csv"'))
    code, err = run(["model", "run", tmp_path / "run.toml", "-o", tmp_path / "out.nc"])
    assert code in (0, 2) and "Traceback" not in err, (rows, err)
    if code == 0:
        phi = xr.load_dataset(tmp_path / "out.nc")["phi_l"].values
        assert phi.min() >= -1e-7 and phi.max() <= 1 + 1e-7
        assert np.allclose(phi.mean(axis=1), phi[0].mean(), atol=1e-6)


FILE_OUTPUTS = ["model run", "model calibrate", "analyze armor", "analyze concentration", "images detect"]
FILE_OUTPUTS += ["images track", "dem read-dumps"]


@pytest.mark.parametrize("command", FILE_OUTPUTS)
def test_a_file_output_in_a_missing_folder_names_that_folder(tmp_path, command):
    inp = malformed_file(tmp_path, MALFORMED[0], SUFFIX.get(command, ".csv"))
    code, err = run(commands(inp, tmp_path / "nope" / "out.file")[command])
    assert code == 2 and "Traceback" not in err
    assert f"its folder {str(tmp_path / 'nope')!r} does not exist" in err and ".partial" not in err


def test_a_bad_frame_inside_a_record_is_one_sentence_for_the_velocity(tmp_path):
    good = np.full((80, 120), 100.0, np.float32)
    good[30:50, 40:60] = 20.0
    paths = [tmp_path / f"f{k}.tif" for k in range(3)]
    for path, pixels in zip(paths, [good, np.where(good > 50, np.nan, good), good]):
        tifffile.imwrite(path, pixels)
    code, err = run(["images", "velocity", *paths, "--px-per-mm", "5", "-o", tmp_path / "v.csv"])
    assert_one_sentence(code, err)
    assert f"frame {str(paths[1])!r} could not be read" in err and "NaN" in err


@pytest.mark.parametrize("scale, words", [(1e3, "1e+03 x the d_small"), (0.1, "0.1 x the d_small")])
def test_a_particle_table_in_other_units_than_the_grain_sizes_is_one_sentence(tmp_path, scale, words):
    path = particles(tmp_path, d=np.array([1.5e-3, 3e-3, 1.5e-3, 3e-3]) * scale)
    code, err = run(["analyze", "kinematics", path, "-o", tmp_path / "k"])
    assert_one_sentence(code, err)
    assert words in err and "--d-small" in err


def test_a_table_of_other_grains_is_measured_with_their_sizes(tmp_path):
    path = particles(tmp_path, d=[5e-3, 10e-3, 5e-3, 10e-3])  # 3.3x the paper's: refused without sizes
    argv = ["analyze", "kinematics", path, "-o", tmp_path / "k"]
    assert "3.33 x the d_small" in run(argv)[1]
    code, err = run(argv + ["--d-small", "5e-3", "--d-large", "10e-3"])
    assert "x the d_small" not in err  # past the size check (this 2-frame table then says what it lacks)


KINEMATICS = (
    Path(__file__).resolve().parents[1] / "docs/studies/column-seeds/runs/u_top_0.05-seed_5/joined/kinematics"
)


@pytest.mark.parametrize(
    "name, text, words",
    [
        ("summary.json", "[1, 2]", "must each hold one JSON object"),
        ("summary.json", '{"z_s": "x"}', "no 'q'"),
        ("velocity_fit.json", "not json", "Expecting value"),
        ("velocity_fit.json", '{"beta": "abc"}', "beta = 'abc' is not a float"),
        ("msd.nc", "x", "did not write"),
    ],
    ids=["list", "keys", "json", "type", "netcdf"],
)
def test_an_edited_kinematics_folder_is_one_sentence(tmp_path, name, text, words):
    folder = tmp_path / "kinematics"
    shutil.copytree(KINEMATICS, folder)
    (folder / name).write_text(text)
    code, err = run(["model", "calibrate", folder, "-o", tmp_path / "m.toml"])
    assert_one_sentence(code, err)
    assert words in err and "analyze the tracks again" in err


def test_the_committed_kinematics_folder_reads_back_whole(tmp_path):
    assert run(["model", "calibrate", KINEMATICS, "-o", tmp_path / "m.toml"])[0] == 0
    written = tomllib.loads((tmp_path / "m.toml").read_text())["model"]
    fit = json.loads((KINEMATICS / "velocity_fit.json").read_text())
    assert written["beta_hat"] == pytest.approx(fit["beta"] * fit["H"], rel=1e-9)


@pytest.mark.parametrize("damage, words", [("torn", "could not be read"), ("columns", "lacks the columns d")])
def test_a_damaged_frame_file_of_a_run_is_one_sentence(tmp_path, damage, words):
    from bedarmor.dem.run import read_frames

    folder = tmp_path / "particles"
    folder.mkdir()
    frame = pd.read_parquet(particles(tmp_path))
    frame.assign(driven=False).to_parquet(folder / "frame-000000.parquet")
    if damage == "torn":
        (folder / "frame-000001.parquet").write_bytes(b"PAR1 torn")
    else:
        frame.drop(columns=["d"]).to_parquet(folder / "frame-000001.parquet")
    with pytest.raises(InputError, match=words):
        read_frames(tmp_path)
    assert len(read_frames(tmp_path, frames=[0])) == len(frame)  # the sound frame still reads


@pytest.mark.parametrize("memory, words", [("-2", "must be at least 0"), ("x", "must be a whole number")])
def test_a_negative_track_memory_is_refused(tmp_path, memory, words):
    """--memory -2 was passed to trackpy as is (exit 0); a whole number >= 0 is required."""
    code, err = run(
        ["images", "track", particles(tmp_path), "--memory", memory, "-o", tmp_path / "t.parquet"]
    )
    assert code == 2 and words in err


@pytest.mark.parametrize(
    "argv",
    [
        ["reproduce", "--scale", "tiny", "--out", ""],
        ["experiment", "f.png", "f.png", "f.png", "--px-per-mm", "20", "-o", " "],
        ["dem", "run", "--out", ""],
    ],
)
def test_an_empty_output_folder_name_is_refused(tmp_path, monkeypatch, argv):
    """--out "" (an unset shell variable) was the working folder: a whole reproduction was written there."""
    monkeypatch.chdir(tmp_path)
    code, err = run(argv)
    assert code == 2 and "an empty name" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", ["inf", "-inf"])
def test_an_infinite_prediction_is_one_sentence_not_a_yes(tmp_path, value):
    """An infinite thickness in a prediction gave RMS inf and verdict yes (the skill's sums skipped it)."""
    t = np.arange(0, 20.0, 0.5)
    growth = 1e-4 * t
    measured, predicted = tmp_path / "m.csv", tmp_path / "p.csv"
    measured.write_text("t,thickness\n" + "".join(f"{a},{b}\n" for a, b in zip(t, growth)))
    cells = [str(b) for b in growth]
    cells[10] = value
    predicted.write_text("t,thickness\n" + "".join(f"{a},{b}\n" for a, b in zip(t, cells)))
    for argv in (["model", "score", predicted, measured], ["analyze", "stages", predicted]):
        code, err = run(argv)
        assert_one_sentence(code, err)
        assert "infinite value in column 'thickness'" in err
