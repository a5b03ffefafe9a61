"""python -m bedarmor.dem.plugin [--force]: build the LAMMPS plugin and print its path."""

import sys

from bedarmor.dem.plugin import build

print(build(force="--force" in sys.argv))
