#!/usr/bin/env bash
# The long DEM studies of issue 11, one after another on this 2-core machine, each resuming where
# its committed record ends (docs/dem.md). Start it early in a session:
#
#   nohup bash benchmarks/dem_studies.sh > /tmp/dem_studies.log 2>&1 &
#
# and before the session stops, measure what ran and commit docs/:
#
#   python benchmarks/dem_column.py measure     # the 60-s runs' next leg
#   python benchmarks/dem_length.py measure     # the full-length bed's next leg (once it runs)
#
# The q study (docs/dem_timestep_q/results.csv) and the engine study (docs/dem_engines/runs-*.json)
# keep each run's result in docs/ as it ends, so they need no measuring step.
set -u
if [ "${1:-}" = "--help" ] || [ "${1:-}" = "-h" ]; then
  sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
  exit 0
fi
cd "$(dirname "$0")/.."
python benchmarks/dem_column.py restore
[ -d docs/dem_length/full/carry ] && python benchmarks/dem_length.py restore
python benchmarks/dem_column.py run                 # both speeds to 60 s, one rank each
python benchmarks/dem_timestep.py --dt 2e-6 &       # q over 5 seeds at 2e-6 s (one core, ~26 min a seed)
(python benchmarks/dem_timestep.py --dt 5e-6 \
  && python benchmarks/dem_engines.py) &             # at 5e-6 s (~10 min a seed), then the engines (one core)
wait
python benchmarks/dem_timestep.py --remeasure      # every row measured by this bedarmor; the verdict
# the paper's 0.2 m bed, first 5 s on two ranks: finished 2026-12-16 (its restart no longer carried),
# so it runs (from the start) only when its committed record is shorter than 5 s
python -c "import json, sys; sys.exit(json.load(open('docs/dem_length/full/legs.json'))[-1]['t1'] < 4.99)" \
  || mpirun -np 2 python benchmarks/dem_length.py run
