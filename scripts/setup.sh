#!/usr/bin/env bash
# Create .venv (if missing) and install sgpo with its test extras into it. Needs only Python 3.10+.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[test]"
