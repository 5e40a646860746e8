#!/usr/bin/env bash
# The wheels a device call carries (.whl/, for the device image's Python 3.12), at the versions this checkout's venv
# runs, so that a GPU run simulates with the MJX the CPU runs and CI use: the workplace's device-wheels tool
# (which pins mujoco 4.0.1 and mujoco-mjx 3.17.0), given our extra dependencies, then its mujoco wheels replaced
# by the venv's.   Usage, from the repository root:  bash bench/device_wheels.sh [PYTHON]  (default .venv/bin/python)
set -euo pipefail
py=${1:-.venv/bin/python}
pinned() { "$py" -c "import sys; from importlib.metadata import version as v; print(' '.join(f'{p}=={v(p)}' for p in sys.argv[1:]))" "$@"; }
bash ../shared/tools/device-wheels.sh $(pinned pydantic pydantic-core annotated-types typing-inspection qpsolvers clarabel)
rm -f .whl/mujoco*
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux2014_x86_64 -d .whl \
    $(pinned mujoco mujoco-core mujoco-mjx mujoco-studio mujoco-studio-wasm)
du -sh .whl
