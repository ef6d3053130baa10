#!/usr/bin/env bash
# One-time set-up on a fresh machine: system library, virtual environment, pinned packages.
set -euo pipefail
cd "$(dirname "$0")/.."

# pyrealsense2 needs libusb at import time.
if ! ldconfig -p 2>/dev/null | grep -q "libusb-1.0.so.0"; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq libusb-1.0-0
fi

PY=${PYTHON:-python3.11}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
# torch==2.13.0 is the CPU wheel (pinned in constraints.txt); never a CUDA build.
.venv/bin/python -m pip install -q -c constraints.txt -e '.[dev]'
.venv/bin/python -c "import diffusivegrain, torch, pyrealsense2, mlflow, dvc; print('set-up OK: torch', torch.__version__)"
