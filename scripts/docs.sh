#!/usr/bin/env bash
# Build the user guide and the API reference (docs/, Sphinx with MyST and autodoc) into build/docs, warnings as errors.
# Relative links are checked by tests/test_docs.py; external ones are not (CI has no internet).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --docs
OMP_NUM_THREADS=1 .venv/bin/python -m sphinx -W --keep-going -b html -q docs build/docs
echo "docs: build/docs/index.html"
