"""The one exception users see: a wrong input, explained in one sentence."""


class InputError(ValueError):
    """An input (config value, file, argument) is outside what bedarmor accepts.

    The message is a single sentence naming the offending field and the allowed range;
    the command line prints it without a traceback and exits with status 2.
    """
