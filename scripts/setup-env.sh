#!/usr/bin/env bash
# Create or update ./.venv with the package installed editable, with the test and ROS extras
# (`pip install -e '.[test,ros]'`), and activate it. Source it (`. scripts/setup-env.sh`) to
# get the venv in the calling shell; run it to just set up. Idempotent: when the stamp of
# setup.py, setup.cfg and package.xml matches the last install and the venv still imports
# rclpy and the package, it does nothing but activate (well under a second).
#
# Environment: PYTHON (interpreter for a new venv, default python3), VENV_DIR (default
# <repo>/.venv), CONTOUR_FORCE_INSTALL=1 to reinstall regardless of the stamp.
#
# The ros-jazzy-* wheels need no ROS installation and no sourced setup.bash: their
# ros_wheels_bootstrapper .pth file re-executes the interpreter once with LD_LIBRARY_PATH
# pointing at the wheels' libraries (guard variable _ROS_WHEELS_BOOTSTRAP_COMPLETE).
# RMW_IMPLEMENTATION is pinned to rmw_fastrtps_cpp, the only RMW the wheels ship.

_contour_setup_env() {
  local repo venv py stamp_file want have
  repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)" || return 1
  venv="${VENV_DIR:-$repo/.venv}"
  py="${PYTHON:-python3}"
  stamp_file="$venv/.contour_control-install-stamp"

  if [ ! -x "$venv/bin/python" ]; then
    echo "setup-env: creating $venv" >&2
    "$py" -m venv "$venv" || return 1
  fi
  want="$(cat "$repo/setup.py" "$repo/setup.cfg" "$repo/package.xml" \
            | "$venv/bin/python" -c 'import hashlib,sys; print(hashlib.sha256(sys.stdin.buffer.read()).hexdigest())')" \
    || return 1
  have="$(cat "$stamp_file" 2>/dev/null || true)"
  if [ "${CONTOUR_FORCE_INSTALL:-0}" = 1 ] || [ "$want" != "$have" ] \
     || ! "$venv/bin/python" -c 'import rclpy, contour_control, hardware_bridge, pytest' >/dev/null 2>&1; then
    echo "setup-env: installing -e '.[test,ros]' into $venv" >&2
    "$venv/bin/python" -m pip install -q --upgrade pip setuptools wheel </dev/null || return 1
    "$venv/bin/python" -m pip install -q -e "$repo[test,ros]" </dev/null || return 1
    echo "$want" >"$stamp_file"
  fi

  export VIRTUAL_ENV="$venv"
  case ":$PATH:" in
    *":$venv/bin:"*) ;;
    *) export PATH="$venv/bin:$PATH" ;;
  esac
  export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
  return 0
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  set -euo pipefail
  _contour_setup_env
else
  _contour_setup_env || return 1
fi
