#!/usr/bin/env bash
# Create .venv (if missing) and install sgpo with its test extras into it. Needs only Python 3.10+.
# --ray: also the ray extra (sgpo study --executor ray; its tests are in the second tier). --docs: also the docs extra.
# --mjlab: also install mjlab (GPU-batched MuJoCo Warp tasks, sgpo_envs.MjlabVecEnv). It is not a pip extra of sgpo:
# pip cannot resolve it together with sgpo's moviepy (SB3's video recorder), since moviepy 2.2.1 declares
# pillow<12 and mjlab's web viewer (mjviser, which sgpo does not use) pillow>=12.2. It goes in first and sgpo's own
# install settles pillow at 11 (pip reports mjviser's bound; mjlab's simulation and sgpo's tests run with it).
set -euo pipefail
cd "$(dirname "$0")/.."
# mjlab 1.6.0 keeps the project's MuJoCo 3.11. mjviser pinned: 0.0.17 depends on mujoco-core 4.x, which installs into
# the same mujoco/ folder as the mujoco 3.11 wheel and leaves it unimportable (libmujoco.so.3.11.0 not found).
MJLAB_PACKAGES=("mjlab==1.6.0" "mujoco-warp==3.11.0" "mjviser==0.0.14" "torch==2.13.0")
mjlab=0
extras="test"
for flag in "$@"; do
    case "$flag" in
        --mjlab) mjlab=1 ;;
        --ray) extras="$extras,ray" ;;
        --docs) extras="$extras,docs" ;;
        *) echo "setup.sh: unknown flag $flag (known: --mjlab, --ray, --docs)" >&2; exit 2 ;;
    esac
done
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
# one install per environment: skipped when .venv already holds this install (same pyproject, same script, same flags)
flags="$(echo "$*" | tr ' ' '+')"
stamp=".venv/.sgpo-install-$(cat pyproject.toml scripts/setup.sh constraints/ci.txt | sha256sum | cut -c1-16)${flags:+$flags}"
if [ -f "$stamp" ]; then
    exit 0
fi
.venv/bin/python -m pip install --quiet --upgrade pip
if [ "$mjlab" = 1 ]; then
    # mjlab's packages and their dependencies are not in the constraints (it needs versions of its own)
    .venv/bin/python -m pip install --quiet "${MJLAB_PACKAGES[@]}" 2> >(grep -v "is ignored" >&2)
    .venv/bin/python -m pip install --quiet -e ".[$extras]"
else
    .venv/bin/python -m pip install --quiet -c constraints/ci.txt -e ".[$extras]"  # the versions CI was tested with
fi
touch "$stamp"
