#!/usr/bin/env bash
# The test suite: set-up if needed, then lint (ruff), format check, type check (mypy) and pytest.
# `--slow` runs the slow tests instead (no lint).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup_env.sh"
# habitat-lab's real dataset reader, config schema and Benchmark loop, in a venv of their own.
source "$(dirname "${BASH_SOURCE[0]}")/setup_habitat_lab_env.sh"
export LP_NUM_THREADS="${LP_NUM_THREADS:-2}"
if [ "${1:-}" = "--slow" ]; then
  shift
  exec .venv/bin/python -m pytest -m slow "$@"
fi
echo "[test] ruff check, ruff format --check, mypy" >&2
.venv/bin/ruff check src tests benchmarks
.venv/bin/ruff format --check --quiet src tests benchmarks
.venv/bin/mypy
exec .venv/bin/python -m pytest "$@"
