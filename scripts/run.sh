#!/usr/bin/env bash
# Set up, then run the main job: the batch simulation of scenario case_c, written to
# out/case_c/ (summary.json, timeseries.csv).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
bash scripts/setup.sh
# shellcheck source=scripts/env.sh
source scripts/env.sh
exec tether-sim run case_c --out out/case_c
