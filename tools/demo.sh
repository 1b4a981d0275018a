#!/usr/bin/env bash
# Set-up, Release build, then the paper's square experiment (Table I) on the embedded simulator:
# prints the summary table and writes trajectory.csv, summary.json and the plots to out/paper_square.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
tools/build.sh
scenario=${1:-paper_square}
./build/src/fleetmpc run "config/${scenario}.yaml" --out "out/${scenario}" --force
