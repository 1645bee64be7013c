#!/usr/bin/env bash
# Install (scripts/setup.sh), then run the main job on its default: `sgpo pipeline` (see README.md).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/sgpo pipeline "$@"
