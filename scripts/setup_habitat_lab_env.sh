#!/usr/bin/env bash
# Creates or reuses the habitat-lab test environment: a second venv with real habitat-lab 0.3.x and
# its pure-Python dependencies (habitat-sim, magnum and corrade have no wheel for this Python: the
# tests stub them). Sourced by scripts/test.sh; sets IMAGINENAV_HABITAT_LAB_PYTHON to its python.
#
# It lives outside the checkout (a fresh clone reuses it) and is rebuilt only when this file
# changes (the stamp is this file's sha256). habitat-lab goes in with --no-deps: its own
# requirements pin opencv-python and imageio-ffmpeg, which the dataset reader, the config schema
# and the Benchmark loop these tests use do not need; numpy 1.26.4 is habitat-lab's pin.
set -euo pipefail
_HL_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
HL_VENV="${IMAGINENAV_HABITAT_LAB_VENV:-${XDG_CACHE_HOME:-$HOME/.cache}/imaginenav/habitat-lab-venv}"
HL_PACKAGES=(
  "numpy==1.26.4" "gym>=0.22,<0.23.1" "attrs>=19.1" "omegaconf>=2.2.3" "hydra-core>=1.2" "numpy-quaternion"
  "tqdm" "imageio>=2.2" "numba>=0.44" "scipy>=1.10.1" "opencv-python-headless<4.10" "pillow"
)
HL_LAB="habitat-lab>=0.3.3,<0.4"
HL_WANT="$(sha256sum "$_HL_ROOT/scripts/setup_habitat_lab_env.sh" | cut -d' ' -f1)"
mkdir -p "$(dirname "$HL_VENV")"
if command -v flock >/dev/null 2>&1; then
  exec 8>"$HL_VENV.lock"
  flock 8
fi
if [ ! -f "$HL_VENV/.stamp" ] || [ "$(cat "$HL_VENV/.stamp")" != "$HL_WANT" ]; then
  echo "[setup] creating the habitat-lab test environment in $HL_VENV (first time: about two minutes)" >&2
  rm -rf "$HL_VENV"
  "${PYTHON:-python3}" -m venv "$HL_VENV"
  if ! { "$HL_VENV/bin/python" -m pip install -q "${HL_PACKAGES[@]}" && \
         "$HL_VENV/bin/python" -m pip install -q --no-deps "$HL_LAB"; } > "$HL_VENV/pip-install.log" 2>&1; then
    grep -v "^WARNING: Location" "$HL_VENV/pip-install.log" >&2 || true
    echo "[setup] the habitat-lab test environment failed to install (log: $HL_VENV/pip-install.log)" >&2
    exit 1
  fi
  echo "$HL_WANT" > "$HL_VENV/.stamp"
fi
if command -v flock >/dev/null 2>&1; then
  flock -u 8
  exec 8>&-
fi
export IMAGINENAV_HABITAT_LAB_PYTHON="$HL_VENV/bin/python"
