"""Settings: every wrong value is one sentence naming the key and the allowed range."""

import numpy as np
import pytest

from bedarmor.continuum.model import initial_cells
from bedarmor.continuum.settings import config_from_dict, load_config, read_profile
from bedarmor.errors import InputError

GOOD = {
    "model": {"beta_hat": 13.0, "S_r": 0.8, "ratio": 318.0, "z_c_hat": 0.5, "phi0": 0.3},
    "solver": {"t_end": 1.0},
}


def with_value(section, key, value):
    values = {s: dict(v) for s, v in GOOD.items()}
    values[section][key] = value
    return values


@pytest.mark.parametrize(
    "section, key, value, words",
    [
        ("model", "D_creep", -1.0, ["D_creep", "(0, inf]"]),
        ("model", "phi0", 1.5, ["phi0", "[0, 1]"]),
        ("model", "z_c_hat", 1.2, ["z_c_hat", "[0, 1]"]),
        ("model", "beta_hat", "abc", ["beta_hat", "not a number"]),
        ("model", "beta_hat", 1e-300, ["beta_hat", "at least 1e-06"]),
        ("model", "colour", 1.0, ["unknown key 'colour'", "beta_hat"]),
        ("solver", "n_cells", 2, ["n_cells", "[4,"]),
        ("solver", "n_cells", 10.5, ["n_cells", "whole number"]),
        ("solver", "spacing", "cubic", ["spacing", "'linear'"]),
    ],
)
def test_wrong_values_get_one_sentence_naming_key_and_range(section, key, value, words):
    with pytest.raises(InputError) as caught:
        config_from_dict(with_value(section, key, value))
    message = str(caught.value)
    assert all(word in message for word in words), message
    assert "\n" not in message and message.endswith(".")


def test_exactly_one_of_diffusivity_or_ratio():
    both = with_value("model", "D_r", 0.03)
    with pytest.raises(InputError, match="exactly one"):
        config_from_dict(both)
    config = config_from_dict(GOOD)
    assert config.model.D_r == pytest.approx(0.8 * 13 / 318) and config.model.ratio == pytest.approx(318)


def test_the_old_names_beta_and_z_c_still_read_and_clash_with_the_new():
    old = {
        "model": {"beta": 13.0, "S_r": 0.8, "ratio": 318.0, "z_c": 0.5, "phi0": 0.3},
        "solver": {"t_end": 1.0},
    }
    assert config_from_dict(old) == config_from_dict(GOOD)
    with pytest.raises(InputError, match="not both"):
        config_from_dict(with_value("model", "beta", 10.0))


@pytest.mark.parametrize("model", [3.0, "text", [1, 2]])
def test_a_model_section_that_is_not_a_table_is_one_sentence(model):
    with pytest.raises(InputError, match=r"\[model\] must be a table"):
        config_from_dict({"model": model, "solver": {"t_end": 1.0}})


def test_log_spacing_needs_t_first_below_t_end():
    values = with_value("solver", "spacing", "log")
    values["solver"]["t_first"] = 2.0
    with pytest.raises(InputError, match="t_first"):
        config_from_dict(values)


def test_a_config_path_that_is_a_folder_is_one_sentence(tmp_path):
    with pytest.raises(InputError, match="is a folder"):
        load_config(tmp_path)


def test_initial_profile_csv_is_averaged_exactly_over_each_cell(tmp_path):
    path = tmp_path / "phi0.csv"
    path.write_text("z_hat,phi\n0,0.1\n1,0.5\n")  # linear: cell average = value at the centre
    cells = initial_cells(read_profile(path, "phi", (0.0, 1.0), "initial profile"), 8)
    np.testing.assert_allclose(cells, 0.1 + 0.4 * (np.arange(8) + 0.5) / 8, atol=1e-15)
    toml = tmp_path / "run.toml"
    toml.write_text('[model]\nbeta_hat = 0\nS_r = 1\nD_r = 0.1\nphi0 = "phi0.csv"\n[solver]\nt_end = 1\n')
    assert str(load_config(toml).model.phi0) == str(path)


def test_bad_initial_profile_file_is_named(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("z,phi\n0,0.1\n1,0.2\n")
    with pytest.raises(InputError, match="header line 'z_hat,phi'"):
        config_from_dict(with_value("model", "phi0", str(path)))
