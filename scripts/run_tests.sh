#!/usr/bin/env bash
# The suite: pytest over tests/ (all tiers unless -m is passed), then colcon test over the ROS
# packages, gated on `colcon test-result` (colcon test itself exits 0 on failures).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
source "$root/scripts/env.sh"
cd "$root"
status=0
python -m pytest "$@" || status=$?
(
  cd ros2_ws
  colcon --log-base log test --event-handlers console_direct- >/dev/null 2>&1 || true
  colcon test-result --all --verbose
) || status=$?
exit $status
