#!/usr/bin/env bash
# Regenerate docs/screenshot.png: a screenshot of the live rerun viewer showing paper case C
# (scripts/screenshot.py), rendered without a screen or GPU.
#
#   bash scripts/screenshot.sh [screenshot.py options, e.g. --out /tmp/shot.png --duration 30]
#
# 1. Installs the Debian packages it needs if any is missing (apt-get; root or sudo):
#    Xvfb, Mesa's software Vulkan driver (lavapipe) with the Vulkan loader, the X client
#    libraries the viewer loads at run time, and ImageMagick for the capture.
# 2. Starts Xvfb on a free display with the Composite extension OFF. With Composite on,
#    the viewer (winit) picks a 32-bit ARGB visual and every capture comes out black.
# 3. Runs scripts/screenshot.py in the project venv with wgpu forced onto Vulkan/lavapipe
#    (rerun's GL backend fails on llvmpipe: "Adapter does not support drawing to texture
#    format R32Float"; the viewer's --headless mode fails with "Failed to get render
#    context").
#    The viewer gets empty XDG data/config homes, so a layout saved by an earlier viewer
#    is not used (and none is saved in yours).
# 4. Stops Xvfb (the script stops the viewer itself) on every exit.
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"

width="${SCREENSHOT_WIDTH:-1600}"
height="${SCREENSHOT_HEIGHT:-1000}"
packages=(xvfb mesa-vulkan-drivers libvulkan1 libx11-xcb1 libxkbcommon-x11-0 libxcursor1
          libxrandr2 libxi6 imagemagick xdotool)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'ok installed' || missing+=("$p")
done
if [[ ${#missing[@]} -gt 0 ]]; then
  sudo=()
  [[ $(id -u) -eq 0 ]] || sudo=(sudo)
  printf 'screenshot: installing %s\n' "${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  "${sudo[@]}" apt-get update -qq
  "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [[ ! -x .venv/bin/python ]]; then
  bash scripts/setup.sh
fi
# shellcheck source=scripts/env.sh
source scripts/env.sh

work="$(mktemp -d)"
xvfb_pid=''
cleanup() {
  if [[ -n $xvfb_pid ]] && kill -0 "$xvfb_pid" 2>/dev/null; then
    kill "$xvfb_pid" 2>/dev/null || true
    wait "$xvfb_pid" 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# -displayfd: Xvfb picks a free display number and writes it once it accepts clients.
Xvfb -displayfd 3 -screen 0 "${width}x${height}x24" -nolisten tcp -extension Composite \
  3>"$work/display" >"$work/xvfb.log" 2>&1 &
xvfb_pid=$!
for _ in $(seq 100); do
  [[ -s $work/display ]] && break
  kill -0 "$xvfb_pid" 2>/dev/null || { cat "$work/xvfb.log" >&2; exit 1; }
  sleep 0.1
done
[[ -s $work/display ]] || { echo 'screenshot: Xvfb did not start' >&2; exit 1; }
export DISPLAY=":$(head -n1 "$work/display")"

lvp="$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n1 || true)"
[[ -n $lvp ]] || { echo 'screenshot: no lavapipe ICD (mesa-vulkan-drivers)' >&2; exit 1; }
export VK_ICD_FILENAMES="$lvp"  # lavapipe only, whatever other ICDs are installed
export WGPU_BACKEND=vulkan
export XDG_RUNTIME_DIR="$work/xdg"
mkdir -m 700 "$XDG_RUNTIME_DIR"
# The native viewer saves its layout per application id (~/.local/share/rerun/blueprints)
# and prefers a saved one to the view's blueprint: a fresh data/config home makes the
# screenshot show RerunView.blueprint and leaves your own viewer's state alone.
export XDG_DATA_HOME="$work/data" XDG_CONFIG_HOME="$work/config"
export RUST_LOG="${RUST_LOG:-error}"  # the viewer's software-rasterizer/Docker warnings

python scripts/screenshot.py --size "${width}x${height}" "$@"
