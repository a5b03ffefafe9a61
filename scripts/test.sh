#!/usr/bin/env bash
# Create the environment if needed, then run the whole test suite.
EXTRAS="test" source "$(dirname "$0")/env.sh"
exec python -m pytest "$@"
