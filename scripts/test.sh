#!/usr/bin/env bash
# Install (scripts/setup.sh), then run the fast tests on two workers; --slow runs the learning tests instead.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
if [ "${1:-}" = "--slow" ]; then
    .venv/bin/python -m pytest -q -n 2 --dist worksteal -m slow
else
    .venv/bin/python -m pytest -q -n 2 --dist worksteal -m "not slow"
fi
