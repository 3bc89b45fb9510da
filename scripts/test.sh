#!/usr/bin/env bash
# Install everything the tests need (Debian packages for the ROS and browser tests, then
# auvplan into .venv with the test extras) and run the whole test suite.
# Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/system-deps.sh
bash scripts/setup.sh
exec .venv/bin/python -m pytest "$@"
