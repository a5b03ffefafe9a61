# Sourced by the other scripts: create .venv (once) and install bedarmor with the extras named in $EXTRAS.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${BEDARMOR_VENV:-$root/.venv}"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install -q --upgrade pip
fi
stamp="$venv/.bedarmor-installed-${EXTRAS:-base}"
if [ ! -f "$stamp" ] || [ "$root/pyproject.toml" -nt "$stamp" ]; then
  "$venv/bin/python" -m pip install -q -e "$root${EXTRAS:+[$EXTRAS]}"
  touch "$stamp"
fi
# bedarmor's own bytecode, compiled once: with PYTHONDONTWRITEBYTECODE set (as on some machines) every
# command would otherwise recompile the package (~0.1 s); a no-op while the sources are unchanged
"$venv/bin/python" -m compileall -q "$root/src/bedarmor" >/dev/null
# bedarmor's LAMMPS plugin (contact_engine = 'lean'), compiled against the wheel's headers; a no-op once built
"$venv/bin/python" -m bedarmor.dem.plugin >/dev/null
export PATH="$venv/bin:$PATH"
cd "$root"
