#!/usr/bin/env bash
# Create .venv and install handtrack with its test tools (idempotent). Usage: scripts/setup.sh [--test]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# Before 0.1.0 the distribution was called "handtrack" (taken on PyPI by another project): drop it.
if .venv/bin/pip show handtrack >/dev/null 2>&1; then
  .venv/bin/pip uninstall --quiet --yes handtrack
fi
if [ "${1:-}" = "--test" ]; then
  .venv/bin/pip install --quiet --disable-pip-version-check -e '.[test]'
  # roslibjs for the browser test of /rosbridge (from the npm registry, integrity-checked).
  .venv/bin/python scripts/fetch_roslib.py
  # Browser tests drive Debian's Chromium (Playwright cannot download its own browser here).
  if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
  fi
else
  .venv/bin/pip install --quiet --disable-pip-version-check -e .
fi
