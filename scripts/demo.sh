#!/usr/bin/env bash
# The main job on the built-in world: set-up if needed, then `imaginenav demo` (extra args pass through).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup_env.sh"
exec .venv/bin/imaginenav demo "$@"
