#!/usr/bin/env bash
# The suite: pytest over tests/ (all tiers unless -m is passed), then colcon test over the ROS
# packages (their test/ folders), gated on `colcon test-result` (colcon test itself exits 0 on
# failures) reporting at least one test.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
source "$root/scripts/env.sh"
cd "$root"
status=0
python -m pytest "$@" || status=$?
(
  cd ros2_ws
  colcon --log-base log test --event-handlers console_direct- >/dev/null 2>&1 || true
  summary="$(colcon test-result --all --verbose)" || { echo "$summary"; exit 1; }
  echo "$summary"
  # no results at all (colcon test crashed, pytest collected nothing) must not pass as 0 failures
  grep -Eq '^Summary: [1-9][0-9]* tests' <<<"$summary" || { echo "colcon test produced no test results" >&2; exit 1; }
) || status=$?
exit $status
