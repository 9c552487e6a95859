#!/usr/bin/env bash
# make demo: the headless-sim instruction switch, Causeway off vs on (causeway_ros/demo.py).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
source "$root/scripts/env.sh"
cd "$root"
exec causeway demo "$@"
