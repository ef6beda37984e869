#!/usr/bin/env bash
# Reproduce the paper's simulation study with the ROS-free CLI: every controller on
# config/simulation.yaml, plots into out/plots. Extra arguments go to contour-sim.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
# shellcheck source=scripts/setup-env.sh
. "$repo/scripts/setup-env.sh"
mkdir -p out/plots
exec contour-sim --config config/simulation.yaml --plots out/plots "$@"
