#!/usr/bin/env bash
# Set up, then run the main job: a live simulation with recording. The simulator and the
# wind node run in one process (`tether-sim live`) on the paper's case C (wind profile +
# 10 m/s gust above 300 m) at real-time factor 1 for 100 s of simulated time, publishing
# the ROS 2 topics, recording every topic to out/live/case_c.mcap and the rerun view to
# out/live/case_c.rrd. Extra arguments go to `tether-sim live` (e.g. --duration 20,
# --rtf 0 for as fast as possible, --rerun spawn to watch it in a viewer instead).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
bash scripts/setup.sh
# shellcheck source=scripts/env.sh
source scripts/env.sh
out=out/live
mkdir -p "$out"
rm -f "$out/case_c.mcap" "$out/case_c.rrd"  # the recorder never overwrites a file
tether-sim live case_c --duration 100 --record "$out/case_c.mcap" --rerun "$out/case_c.rrd" "$@"
printf 'run: wrote %s and %s; replay with: tether-sim replay %s\n' \
  "$out/case_c.mcap" "$out/case_c.rrd" "$out/case_c.mcap" >&2
