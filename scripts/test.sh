#!/usr/bin/env bash
# THE test command: set up ./.venv (scripts/setup-env.sh), isolate ROS 2 traffic to this
# machine and this run, and run pytest. Arguments go to pytest (`scripts/test.sh -k bridge`).
#
# ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST keeps DDS discovery on loopback. ROS_DOMAIN_ID (unless
# given) is drawn per run from 1..101 by scripts/pick_ros_domain.py, skipping domains whose
# Fast DDS discovery ports are bound, so two runs on one machine do not see each other.
# A run that collects no test fails (pytest exit 5 is turned into 1 with a message).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=scripts/setup-env.sh
. "$repo/scripts/setup-env.sh"

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(python "$repo/scripts/pick_ros_domain.py")}"
echo "test.sh: ROS_DOMAIN_ID=$ROS_DOMAIN_ID ROS_AUTOMATIC_DISCOVERY_RANGE=$ROS_AUTOMATIC_DISCOVERY_RANGE" >&2

rc=0
python -m pytest -q "$@" || rc=$?
if [ "$rc" -eq 5 ]; then
  echo "test.sh: pytest collected no tests (exit 5): failing" >&2
  exit 1
fi
exit "$rc"
