"""A study run's legs measured and judged as one run (issues 11, 21 and 22): `case_numbers` joins the
legs (`dem.legs`) and gives them the numbers `report.dem.analyze_run` gives a run, below one top.
"""

import json
import shutil

from bedarmor.dem.legs import (
    VOLUME_FIELD,
    drift,
    joined,
    joined_kinematics,
    joined_volume,
    leg_msds,
    legs_of,
    pooled_msd,
    pooled_profile,
)
from bedarmor.dem.measurement import ARMOR_SMOOTH, armor_numbers, msd_record_numbers
from bedarmor.measure.armor import armor_metrics
from bedarmor.measure.top import DRIVING_BASE
from bedarmor.report import dem as report_dem
from bedarmor.report.kinematics import write_kinematics


def case_numbers(case_dir, config):
    """The numbers `report.dem.analyze_run` gives a run, from its legs, all below one top (the driving
    layer's base, legs.json z_top); writes case_dir/joined/."""
    field, com, blocks = joined(case_dir)
    top = float(legs_of(case_dir)[0]["z_top"])
    field.attrs.update(z_s=top, top_method=DRIVING_BASE)
    out = case_dir / "joined"
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    field.to_netcdf(out / "phi_l.nc")
    metrics = armor_metrics(field, z_s=top, smooth=ARMOR_SMOOTH)
    metrics.to_csv(out / "armor.csv")
    volume = joined_volume(case_dir)
    if volume is not None:  # every bed grain over the cell: the armor the round-4 rules judge
        volume.attrs.update(z_s=top, top_method=DRIVING_BASE)
        volume.to_netcdf(out / VOLUME_FIELD)
        armor_metrics(volume, z_s=top, smooth=ARMOR_SMOOTH).to_csv(out / "armor_volume.csv")
    t_end = float(com.index.max())
    profile = pooled_profile(blocks, 0.5 * t_end)
    result = joined_kinematics(case_dir, com, profile, top, config)
    write_kinematics(result, out / "kinematics")
    drift(blocks, com, top).to_csv(out / "drift.csv", index=False)
    dense = leg_msds(case_dir, "msd_dense.nc")
    numbers = {
        **result.summary(),
        **msd_record_numbers(result.msd, pooled_msd(dense) if dense else None, config, top),
        **armor_numbers(field, metrics, config),
        **report_dem.calibrated_model_numbers(result, field, metrics, out, config),
        "t_end": t_end,
    }
    (out / "kinematics" / "summary.json").write_text(json.dumps(numbers, indent=2))
    return numbers, field, metrics, profile, result.fit
