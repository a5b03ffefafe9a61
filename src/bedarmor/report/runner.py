"""One runner for resumable work (issue 33 part 2): a folder's stages, each with its inputs' hash, its
outputs and its compute, the files a cache.

A finished stage leaves stages/NAME.json (its inputs and their hash) beside its outputs; run again with
the same inputs it is skipped, with other inputs it is refused in one sentence naming the first input
that changed (or, for a folder whose inputs grow, computed again: changed="recompute").
`bedarmor reproduce` (`reproduce.Stages`, whose stages' outputs are their claims rows), `bedarmor
experiment` (`experiment.ExperimentStages`, whose stages chain by the hashes of the stages they
follow) and `bedarmor dem study` (`study.join_study`, whose join's inputs are the runs' leg
records) run on it.
"""

import hashlib
import json
from pathlib import Path

from bedarmor.errors import InputError
from bedarmor.fileio import read_json, write_text_atomic


def digest(inputs):
    """A short hash of a stage's inputs."""
    return hashlib.sha256(json.dumps(inputs, sort_keys=True, default=str).encode()).hexdigest()[:16]


def first_difference(old, new, where=""):
    """The first key (dotted path) whose value differs between two nested dicts, as 'key: old -> new'."""
    for key in sorted(set(old) | set(new), key=str):
        a, b = old.get(key, "(absent)"), new.get(key, "(absent)")
        path = f"{where}.{key}" if where else str(key)
        if isinstance(a, dict) and isinstance(b, dict):
            found = first_difference(a, b, path)
            if found:
                return found
        elif a != b:
            return f"{path}: {a!r} -> {b!r}"
    return ""


class StageRunner:
    """The stages of one output folder `out`. `what` names the folder in messages ("a reproduction"),
    `again` says how to start over; `base` inputs are shared by every stage; changed: "refuse" a
    stage finished from other inputs (one sentence), or "recompute" it."""

    def __init__(self, out, what, again, base=None, changed="refuse"):
        self.out = Path(out)
        self.folder = self.out / "stages"
        self.folder.mkdir(parents=True, exist_ok=True)
        self.what, self.again, self.base = what, again, dict(base or {})
        self.changed = changed
        self.hashes = {}

    def inputs_of(self, inputs=None, after=()):
        """A stage's inputs: the shared ones, its own, and the hashes of the stages it follows."""
        chained = {"after": {name: self.hashes[name] for name in after}} if after else {}
        return {**self.base, **(inputs or {}), **chained}

    def finished(self, name, inputs, outputs=()):
        """True where the stage finished from these inputs and its outputs (paths under `out`) are all
        there; one sentence where it finished from other inputs."""
        record = self.folder / f"{name}.json"
        if not record.exists():
            return False
        saved = read_json(record, what=f"the record of stage {name}")
        if saved.get("hash") != digest(inputs):
            if self.changed == "recompute":
                return False
            change = first_difference(saved.get("inputs", {}), json.loads(json.dumps(inputs, default=str)))
            raise InputError(
                f"{str(self.out)!r} holds {self.what} whose {name} stage was computed from other inputs "
                f"({change or 'unrecorded inputs'}); {self.again}."
            )
        if not all((self.out / output).exists() for output in outputs):
            return False
        self.hashes[name] = digest(inputs)
        return True

    def mark(self, name, inputs):
        """Record the stage as finished from `inputs` (after its outputs are written)."""
        record = {"inputs": inputs, "hash": digest(inputs)}
        write_text_atomic(self.folder / f"{name}.json", json.dumps(record, indent=2, default=str))
        self.hashes[name] = digest(inputs)

    def run(self, name, inputs, outputs, compute, force=False):
        """compute() unless the stage finished from `inputs` with its `outputs` (force: compute it
        anyway); then mark it. Returns True where it computed."""
        if not force and self.finished(name, inputs, outputs):
            return False
        compute()
        self.mark(name, inputs)
        return True
