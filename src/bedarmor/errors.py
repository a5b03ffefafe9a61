"""The one exception users see: a wrong input, explained in one sentence."""


class InputError(ValueError):
    """An input (config value, file, argument) is outside what bedarmor accepts.

    The message is a single sentence naming the offending field and the allowed range;
    the command line prints it without a traceback and exits with status 2.
    """


def check_grain_diameters(d_small, d_large):
    """Raise InputError unless 0 < d_small < d_large [m]."""
    if not 0 < d_small < d_large:
        raise InputError(f"grain diameters need 0 < d_small < d_large (got {d_small:g} and {d_large:g} m).")


def brief(err, limit=160):
    """A library's error as one short clause for an InputError: its first line, at most `limit`
    characters (some libraries explain themselves over many lines)."""
    text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
