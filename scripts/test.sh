#!/usr/bin/env bash
# The whole test suite, set-up included (what CI runs):
#
#   scripts/test.sh            # setup if needed, then every test (lint, unit, integration, scenarios)
#   scripts/test.sh --fast     # skip the long full-stack scenario tests
#   scripts/test.sh -- -k graph   # extra pytest arguments after --
#
# The exit code is pytest's.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
MARK="scenario or not scenario"
EXTRA=()
while [ $# -gt 0 ]; do
  case "$1" in
    --fast) MARK="not scenario"; shift;;
    --) shift; EXTRA=("$@"); break;;
    *) EXTRA+=("$1"); shift;;
  esac
done
bash "$ROOT/scripts/setup.sh"
set +u
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
set -u
ROS_LOG_DIR="$(mktemp -d -t uav_test_logs.XXXXXX)"
export ROS_LOG_DIR
export PYTHONDONTWRITEBYTECODE=1
cd "$ROOT"
echo "[test] pytest -m '$MARK' (ROS logs in $ROS_LOG_DIR)"
set +e
python -m pytest -p no:cacheprovider -m "$MARK" tests "${EXTRA[@]}"
rc=$?
set -e
exit "$rc"
