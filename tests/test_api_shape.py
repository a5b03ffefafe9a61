"""The public API's shape (issue 33 part 3): data positional, options keyword-only; result types in `ba`."""

import inspect

import bedarmor as ba


def verbs_with_four_or_more_parameters():
    out = {}
    for name in ba.__all__:
        obj = getattr(ba, name)
        if callable(obj) and not inspect.isclass(obj) and len(inspect.signature(obj).parameters) >= 4:
            out[name] = inspect.signature(obj).parameters.values()
    return out


def test_most_verbs_with_four_or_more_parameters_take_their_options_by_keyword():
    verbs = verbs_with_four_or_more_parameters()
    keyword = [name for name, ps in verbs.items() if any(p.kind == p.KEYWORD_ONLY for p in ps)]
    assert len(verbs) >= 15 and len(keyword) >= 0.8 * len(verbs), sorted(set(verbs) - set(keyword))


def test_the_result_types_are_exported_and_are_what_the_verbs_return():
    for name in ("KinematicsResult", "VelocityFit", "StageResult", "RunConfig", "FitResult", "DemConfig"):
        assert inspect.isclass(getattr(ba, name)), name
    assert inspect.signature(ba.analyze_kinematics).return_annotation in (
        ba.KinematicsResult,
        "KinematicsResult",
    )
    assert inspect.signature(ba.stage_test).return_annotation in (ba.StageResult, "StageResult")
