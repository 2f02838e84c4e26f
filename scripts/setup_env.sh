#!/usr/bin/env bash
# Creates or reuses .venv at the repository root with imaginenav installed, and makes sure Mesa's
# EGL (headless OpenGL on the CPU) is present. Sourced by scripts/demo.sh and scripts/test.sh.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

have_egl() {
  ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1' && \
    { ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa.so.0' || ls /usr/lib/*/libEGL_mesa.so.0 >/dev/null 2>&1; } && \
    { ls /usr/lib/*/dri/swrast_dri.so >/dev/null 2>&1 || ls /usr/lib/*/dri/libdril_dri.so >/dev/null 2>&1 || ls /usr/lib/*/dri/*_dri.so >/dev/null 2>&1; }
}
EGL_PACKAGES="libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1"
if ! have_egl; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "[setup] installing Mesa EGL: $EGL_PACKAGES" >&2
    apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $EGL_PACKAGES >/dev/null
  else
    echo "[setup] Mesa's EGL is missing. Install it, then run this again:" >&2
    echo "        sudo apt-get install -y $EGL_PACKAGES   (Debian/Ubuntu)" >&2
    exit 1
  fi
fi

PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  echo "[setup] creating .venv" >&2
  "$PY" -m venv .venv
fi
STAMP=.venv/.imaginenav-installed
WANT="$(cat pyproject.toml | sha256sum | cut -d' ' -f1)"
# Two scripts started together (an eval and a training run) must not run pip at once: the second
# waits for the first's install, then finds the stamp written.
if command -v flock >/dev/null 2>&1; then
  exec 9>.venv/.install.lock
  flock 9
fi
if [ ! -f "$STAMP" ] || [ "$(cat "$STAMP")" != "$WANT" ]; then
  echo "[setup] installing imaginenav and its dependencies into .venv (first time: a few minutes)" >&2
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
  if ! .venv/bin/python -m pip install -q -e ".[test,bench,ros]" > .venv/pip-install.log 2>&1; then
    grep -v "^WARNING: Location" .venv/pip-install.log >&2 || true
    echo "[setup] pip install failed (log: .venv/pip-install.log)" >&2
    exit 1
  fi
  .venv/bin/python -c "import imaginenav, moderngl, torch, torchvision" || { echo "[setup] install failed" >&2; exit 1; }
  echo "$WANT" > "$STAMP"
fi
if command -v flock >/dev/null 2>&1; then
  flock -u 9
  exec 9>&-
fi
