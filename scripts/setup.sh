#!/usr/bin/env bash
# Create (or reuse) the project's virtual environment in .venv and install auvplan into it
# with the development and the viz extras (Foxglove MCAP and live server, ROS bags). The dev
# extra includes the sb3 extra (Stable-Baselines3 and torch==2.13.0, whose CPU build pip
# takes from the machine's wheel folder), so the tests marked sb3 run too. Safe to run
# again: it only installs what is missing.
#
# On Debian the venv is made from Debian's Python (/usr/bin/python3) with
# --system-site-packages, so it also sees Debian's ROS 1 packages (rospy lives there):
# the `auvplan ros-adapter` node and its tests run from the same venv.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -z ${PYTHON:-} ]]; then
  if [[ -x /usr/bin/python3 ]]; then PYTHON=/usr/bin/python3; else PYTHON=python3; fi
fi
if [[ ! -x .venv/bin/python ]]; then
  if ! "$PYTHON" -c "import ensurepip" 2>/dev/null; then
    # Debian ships venv's pip bootstrap separately (python3-venv)
    if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
    else
      echo "error: $PYTHON cannot create a venv; install Debian's python3-venv" >&2
      exit 1
    fi
  fi
  "$PYTHON" -m venv --system-site-packages .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[dev,viz]'
