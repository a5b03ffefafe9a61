#!/usr/bin/env bash
# The main job: create the environment if needed, then reproduce the paper on small defaults.
EXTRAS="" source "$(dirname "$0")/env.sh"
exec bedarmor reproduce --out "${1:-results}" "${@:2}"
