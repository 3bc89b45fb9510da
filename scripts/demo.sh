#!/usr/bin/env bash
# Install auvplan into .venv and run the thesis experiments: `auvplan demo`.
# Extra arguments go to `auvplan demo` (e.g. --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/auvplan demo "$@"
