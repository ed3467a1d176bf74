#!/usr/bin/env bash
# Set up and run the server on the built-in synthetic scene: http://127.0.0.1:8000/
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
exec .venv/bin/handtrack serve --config config.yaml "$@"
