#!/usr/bin/env bash
# Set up and run every check: ruff, mypy, then the whole pytest suite (unit, end-to-end, browser).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --test
.venv/bin/ruff check pipeline server tests
.venv/bin/mypy
# pytest exits 5 when it collected no test: that is a failure here, as is any other non-zero code.
.venv/bin/python -m pytest "$@"
