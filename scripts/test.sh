#!/usr/bin/env bash
# The test suite: set-up if needed, then pytest. `--slow` runs the slow tests instead.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup_env.sh"
export LP_NUM_THREADS="${LP_NUM_THREADS:-2}"
if [ "${1:-}" = "--slow" ]; then
  shift
  exec .venv/bin/python -m pytest -m slow "$@"
fi
exec .venv/bin/python -m pytest "$@"
