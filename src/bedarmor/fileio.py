"""Files written whole or not at all: a kill during a write never leaves a torn state file."""

import os
from pathlib import Path


def write_text_atomic(path, text):
    """Write text to path through a temporary file in the same folder and a rename (atomic on POSIX);
    return the path."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(text)
    os.replace(partial, path)
    return path
