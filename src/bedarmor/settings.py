"""Typed TOML settings: the allowed keys of a table, their checks, reading and writing TOML.

Every wrong value is reported as one sentence naming the section, the key and the allowed range
(an ``InputError``); the command line prints it and exits with status 2. The continuum model
(`continuum.settings`) and the DEM (`dem.settings`) describe their tables with `Key`.
"""

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from bedarmor.errors import InputError, brief


@dataclass(frozen=True)
class Key:
    """One allowed TOML key: its type, its closed or open range, and what it means (with units)."""

    help: str
    kind: type = float
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    default: object = None
    required: bool = False
    choices: tuple = ()


def check_value(section, name, key, value):
    """Return value converted to key.kind, or raise one sentence saying what is wrong."""
    where = f"[{section}] {name}"
    if key.kind is object:
        return value
    if key.kind is str:
        if not isinstance(value, str) or (key.choices and value not in key.choices):
            raise InputError(f"{where} = {value!r} must be one of {', '.join(map(repr, key.choices))}.")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where} = {value!r} is not a number; it is the {key.help}.")
    if not math.isfinite(value):
        raise InputError(f"{where} = {value!r} must be a finite number; it is the {key.help}.")
    if key.kind is int and value != int(value):
        raise InputError(f"{where} = {value!r} must be a whole number.")
    value = key.kind(value)
    below = value <= key.low if key.low_open else value < key.low
    if not math.isfinite(value) or below or value > key.high:
        low = "(" if key.low_open else "["
        raise InputError(
            f"{where} = {value!r} is outside the allowed range {low}{key.low:g}, {key.high:g}]; it is the "
            f"{key.help}."
        )
    return value


def check_section(section, values, keys):
    """Validate one TOML table against its allowed keys; fill defaults."""
    if not isinstance(values, dict):
        raise InputError(f"[{section}] must be a table of keys, not {type(values).__name__} {values!r}.")
    unknown = sorted(set(values) - set(keys))
    if unknown:
        raise InputError(f"[{section}] has unknown key {unknown[0]!r}; allowed keys are {', '.join(keys)}.")
    checked = {}
    for name, key in keys.items():
        if name in values:
            checked[name] = check_value(section, name, key, values[name])
        elif key.required:
            raise InputError(f"[{section}] is missing the required key {name!r} ({key.help}).")
        else:
            checked[name] = key.default
    return checked


def read_toml(path):
    """The tables of a TOML file (InputError, one sentence, when it is missing or malformed)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"config file {str(path)!r} is a folder, not a TOML file.")
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"config file {str(path)!r} does not exist.") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"config file {str(path)!r} could not be read ({brief(err)}).") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"config file {str(path)!r} is not valid TOML ({brief(err)}).") from None


def toml_comment(text):
    """A TOML comment line of text: control characters (a newline would end the comment and start
    a key) become spaces."""
    return "# " + "".join(c if c.isprintable() else " " for c in str(text)) + "\n"


def to_toml(values):
    """A nested dict of numbers, strings and booleans as TOML text (tables for nested dicts), every
    string escaped (tomli-w): a value never writes a key of its own."""
    import tomli_w

    def plain(value):
        if isinstance(value, dict):
            return {str(k): plain(v) for k, v in value.items()}
        return value.item() if hasattr(value, "item") and not isinstance(value, (str, bytes)) else value

    return tomli_w.dumps(plain(values))
