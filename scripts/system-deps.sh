#!/usr/bin/env bash
# Debian packages the integration tests need: ROS 1 (roscore, rospy and the standard message
# packages) for the `ros` tests, Chromium and its driver for the `browser` tests.
# Installs whatever is missing (as root, or through sudo); does nothing when all are there.
set -euo pipefail
PACKAGES=(ros-core python3-rospy python3-std-msgs python3-geometry-msgs python3-nav-msgs
          python3-std-srvs python3-visualization-msgs python3-rosbag chromium chromium-driver)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]} == 0)); then
  exit 0
fi
echo "== installing Debian packages: ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null; then SUDO="sudo"; else
    echo "error: need root (or sudo) to install: ${missing[*]}" >&2
    exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
