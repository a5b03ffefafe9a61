"""One top of the bed for every source (docs/parameters.md, "One top of the bed"; issue 21, part 1)."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from bedarmor.cli import main
from bedarmor.continuum.calibrate import calibrate
from bedarmor.dem import measurement
from bedarmor.measure import kinematics as kin
from bedarmor.measure.armor import armor_metrics
from bedarmor.measure.concentration import concentration_field
from bedarmor.measure.particles import SPECIES
from bedarmor.measure.top import DRIVING_BASE, HALF_SATURATED, bed_top, driving_layer_base

D_S, D_L = 1.5e-3, 3.0e-3
SMALL_ROWS = np.arange(0.8e-3, 15e-3, 1.6e-3)  # centres of the small grains' rows [m]
ARMOR_BASE = SMALL_ROWS[-1] + D_S / 2  # m: the large grains' rows start here
BED_TOP = ARMOR_BASE + 2 * D_L  # m: where the driving layer rests


def rows(x, z, d, species, driven=False):
    return pd.DataFrame({"x": x, "z": z, "d": d, "species": species, "driven": driven})


def layered_bed(armor_spacing=3.2e-3, width=0.064, frames=2):
    """2-D disks: small grains on a square lattice up to ARMOR_BASE, two rows of large grains above it at
    the given streamwise spacing (3.2 mm: packed like the bed; wider: dilated), and a driving layer
    of large grains resting on them (base at BED_TOP), flagged `driven`."""
    xs = np.arange(0.8e-3, width, 1.6e-3)
    gx, gz = np.meshgrid(xs, SMALL_ROWS)
    small = rows(gx.ravel(), gz.ravel(), D_S, "small")
    ax = np.arange(armor_spacing / 2, width, armor_spacing)
    centres = (ARMOR_BASE + D_L / 2, ARMOR_BASE + 1.5 * D_L)
    armor = pd.concat([rows(ax, np.full(ax.size, z), D_L, "large") for z in centres])
    dx = np.arange(1.6e-3, width, 3.2e-3)
    driving = rows(dx, np.full(dx.size, BED_TOP + D_L / 2), D_L, "large", driven=True)
    one = pd.concat([small, armor, driving], ignore_index=True)
    table = pd.concat([one.assign(frame=k, t=float(k)) for k in range(frames)], ignore_index=True)
    table["species"] = pd.Categorical(table["species"], dtype=SPECIES)
    return table


def test_the_top_of_a_driven_bed_is_the_driving_layers_base():
    table = layered_bed()
    assert driving_layer_base(table) == pytest.approx(BED_TOP, abs=1e-12)
    top, how = bed_top(table)
    assert top == pytest.approx(BED_TOP) and how == DRIVING_BASE
    field = concentration_field(table, 5e-4)
    assert field.attrs["z_s"] == pytest.approx(BED_TOP) and field.attrs["top_method"] == DRIVING_BASE
    # the driving layer is not bed: no packing and no large grains of it in the field
    wide = concentration_field(table, 5e-4, z_range=(0.0, 0.03))
    bed = concentration_field(table[~table["driven"]].drop(columns="driven"), 5e-4, z_range=(0.0, 0.03))
    np.testing.assert_array_equal(wide["packing"].values, bed["packing"].values)
    np.testing.assert_array_equal(wide["phi_l"].values, bed["phi_l"].values)
    assert np.all(wide["packing"].values[:, wide["z"].values > BED_TOP] == 0.0)


def test_without_a_driving_layer_the_top_is_the_half_saturated_packing():
    table = layered_bed()
    bed = table[~table["driven"]].drop(columns="driven")
    top, how = bed_top(bed, 5e-4)
    assert how == HALF_SATURATED
    assert BED_TOP - D_L / 2 < top < BED_TOP + 1e-4  # the packing falls through the top row of disks


def test_a_dilated_armor_under_the_drive_is_armor_and_its_solid_is_smaller():
    """The issue's look-alike: large grains at packing 0.17, under half the bed's saturated value."""
    packed = armor_metrics(concentration_field(layered_bed(3.2e-3), 5e-4))
    dilated = armor_metrics(concentration_field(layered_bed(12.8e-3), 5e-4))
    for metrics in (packed, dilated):
        assert metrics["thickness"].iloc[-1] == pytest.approx(BED_TOP - ARMOR_BASE, abs=7.5e-4)
    ratio = dilated["thickness_solid"].iloc[-1] / packed["thickness_solid"].iloc[-1]
    assert ratio == pytest.approx(0.25, rel=0.15)  # four times fewer large grains in the same layer
    assert packed["thickness_solid"].iloc[-1] == pytest.approx(packed["thickness"].iloc[-1], rel=0.15)


def test_large_grains_among_the_driving_grains_are_excluded_on_both_sides():
    table = layered_bed()
    risen = rows([5e-3], [BED_TOP + D_L / 2 + 1e-4], D_L, "large").assign(frame=1, t=1.0)
    risen["species"] = pd.Categorical(risen["species"], dtype=SPECIES)
    with_risen = pd.concat([table, risen], ignore_index=True)
    a = armor_metrics(concentration_field(table, 5e-4))
    b = armor_metrics(concentration_field(with_risen, 5e-4))
    assert b["z_sa"].max() <= BED_TOP + 1e-12
    np.testing.assert_allclose(a["thickness"], b["thickness"], atol=2.5e-4)


def test_cli_and_reproduction_measure_a_dem_run_against_one_top(tiny_dem, tmp_path):
    """The DEM's armor, its kinematics and the model calibrated from them share the driving layer's
    base as their top, through the reproduction's path and through the CLI; a freshly mixed bed
    reads no armor at t = 0."""
    config, out, frames = tiny_dem
    top = driving_layer_base(frames)
    field, metrics = measurement.dem_armor(frames, config)
    assert field.attrs["z_s"] == pytest.approx(top, rel=1e-12)
    assert metrics["thickness"].iloc[0] == 0.0 and metrics["thickness_solid"].iloc[0] == 0.0
    bed = frames[~frames["driven"]]
    result = measurement.dem_kinematics(bed, top, config)
    assert result.z_s == top
    auto = kin.analyze(frames, dz=config.d_small / 2, depth_step=config.d_small, max_lag=10, z_bottom=0.0)
    assert auto.z_s == pytest.approx(top, rel=1e-12) and auto.top_method == DRIVING_BASE
    assert result.accepted_fit is not None
    assert calibrate(result, field=field).scales.H == pytest.approx(top, rel=1e-12)
    shutil.copytree(out, tmp_path / "run")
    assert main(["dem", "measure", str(tmp_path / "run")]) == 0  # the reproduction's measurement, by the CLI
    measured = json.loads((tmp_path / "run" / "measurements.json").read_text())
    assert measured["z_s"] == pytest.approx(top, rel=1e-12) and measured["top_method"] == DRIVING_BASE
    frames.to_parquet(tmp_path / "grains.parquet")
    assert (
        main(["analyze", "concentration", str(tmp_path / "grains.parquet"), "-o", str(tmp_path / "c.nc")])
        == 0
    )
    assert main(["analyze", "armor", str(tmp_path / "c.nc"), "-o", str(tmp_path / "a.csv")]) == 0
    cli = pd.read_csv(tmp_path / "a.csv", index_col="t")
    assert cli["thickness"].iloc[0] == 0.0


@pytest.mark.parametrize("keep_y", [True, False])
def test_a_sheet_without_its_driving_layer_has_one_top_in_concentration_and_kinematics(
    tiny_dem, tmp_path, keep_y
):
    """Issue 34 part 6: on a DEM table without its driving layer (a laser sheet cut from it, y kept),
    `analyze concentration` found the half-saturated top and `analyze kinematics` said "no bed surface
    found" (it measured the sheet's packing volumetrically). Both now find it, within a bin."""
    _, _, frames = tiny_dem
    bed = frames[~frames["driven"]].drop(columns="driven")
    sheet = bed[(bed["y"] - bed["y"].mean()).abs() < bed["d"] / 2]
    sheet = sheet if keep_y else sheet.drop(columns="y")
    sheet.to_parquet(tmp_path / "sheet.parquet")
    assert (
        main(["analyze", "concentration", str(tmp_path / "sheet.parquet"), "-o", str(tmp_path / "c.nc")]) == 0
    )
    assert main(["analyze", "kinematics", str(tmp_path / "sheet.parquet"), "-o", str(tmp_path / "k")]) == 0
    from bedarmor.measure.field import read_field

    field_top = read_field(tmp_path / "c.nc").attrs["z_s"]
    kinematics_top = json.loads((tmp_path / "k" / "summary.json").read_text())["z_s"]
    assert abs(field_top - kinematics_top) <= 0.5 * D_S / 2  # half the kinematics' bin (d_s / 2)
    assert bed["z"].quantile(0.9) < kinematics_top < bed["z"].max() + D_L
