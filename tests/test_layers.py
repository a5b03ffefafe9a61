"""The package's layers (docs/architecture.md): imports run one way, sources never import each other.

  base      errors, fileio, physics, settings, _version, data  imports nothing of bedarmor above it
  measure   ParticleTable, ConcentrationField, stereology, surface, armor, kinematics
  sources   continuum/, dem/, imaging/                       base + measure, never each other
  report    report/                                          anything below
  cli       cli.py                                           anything below
  api       bedarmor/__init__.py (lazy)                      anything

Every import is walked, function-level ones included.
"""

import ast
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import bedarmor

PACKAGE = Path(bedarmor.__file__).parent
LAYERS = {"base": 0, "measure": 1, "sources": 2, "report": 3, "cli": 4, "api": 5}
SOURCES = ("continuum", "dem", "imaging")


def module_name(path):
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module):
    """(layer name, group): the group tells sources apart."""
    parts = module.split(".")
    if module == "bedarmor":
        return "api", None
    top = parts[1]
    if top in SOURCES:
        return "sources", top
    if top in ("measure", "report"):
        return top, None
    if top in ("cli", "__main__"):  # __main__: `python -m bedarmor`
        return "cli", None
    if top in ("_version", "errors", "fileio", "physics", "settings", "data"):
        return "base", None
    raise AssertionError(
        f"{module} belongs to no layer; add it to tests/test_layers.py and docs/architecture.md"
    )


def imported_modules(path):
    """Every bedarmor module a file imports, at any depth of its code."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names if a.name.split(".")[0] == "bedarmor"]
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "bedarmor":
            if node.module == "bedarmor":  # from bedarmor import physics -> bedarmor.physics
                found += [(f"bedarmor.{a.name}", node.lineno) for a in node.names]
            else:
                found.append((node.module, node.lineno))
    return found


def violations(files):
    bad = []
    for path in files:
        importer = module_name(path)
        layer, group = layer_of(importer)
        for imported, line in imported_modules(path):
            if importer == "bedarmor":
                continue
            if imported == "bedarmor.__version__":
                imported = "bedarmor"
            other, other_group = layer_of(imported)
            upward = LAYERS[other] > LAYERS[layer]
            across = layer == other == "sources" and group != other_group
            if upward or across:
                bad.append(
                    f"{path.relative_to(PACKAGE.parent)}:{line} ({layer}) imports {imported} ({other})"
                )
    return bad


def test_imports_run_down_the_layers_and_never_across_sources():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 30
    assert violations(files) == []


def test_the_checker_catches_an_upward_and_a_sideways_import(tmp_path, monkeypatch):
    fake = tmp_path / "bedarmor"
    (fake / "measure").mkdir(parents=True)
    (fake / "dem").mkdir()
    (fake / "measure" / "bad.py").write_text("def f():\n    from bedarmor.report import dem\n")
    (fake / "dem" / "bad.py").write_text("from bedarmor.imaging import render\n")
    (fake / "dem" / "good.py").write_text(
        "from bedarmor.measure import armor\nfrom bedarmor import physics\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    found = violations(sorted(fake.rglob("*.py")))
    assert len(found) == 2 and "report" in found[0] + found[1] and "imaging" in found[0] + found[1]


def test_import_bedarmor_is_light_and_exposes_the_verbs():
    code = (
        "import sys, time; t = time.perf_counter(); import bedarmor as ba; dt = time.perf_counter() - t; "
        "heavy = [m for m in ('numba', 'lammps', 'xarray', 'matplotlib', 'trackpy') if m in sys.modules]; "
        "print(dt, heavy, len(ba.__all__))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert float(out[0]) < 1.0 and out[1] == "[]"
    assert int(out[2]) >= 20


@pytest.mark.parametrize("name", [n for n in bedarmor.__all__ if n != "__version__"])
def test_every_public_verb_resolves_with_numpydoc_and_type_hints(name):
    value = getattr(bedarmor, name)
    doc = value.__doc__ or ""
    assert doc.strip(), f"bedarmor.{name} has no docstring"
    if inspect.isfunction(value):
        assert "Parameters\n" in inspect.cleandoc(doc) and "Returns\n" in inspect.cleandoc(doc), name
        assert inspect.signature(value).return_annotation is not inspect.Signature.empty, name
