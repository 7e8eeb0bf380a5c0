#!/usr/bin/env bash
# Renders a recording in the real Rerun viewer, headless with software Vulkan, to a PNG: what
# a user sees when opening the file.
#
#   tests/render-screenshot.sh [RUN.rrd] [OUT.png]
#
# Without RUN.rrd it records scenes/paper-balance.ron first. Installs the viewer (PyPI
# rerun-sdk, matching the rerun crate) and Mesa's Vulkan drivers (Debian) when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
rrd=${1:-}
out=${2:-target/screenshot.png}

if ! rerun --version 2>/dev/null | grep -q '0\.36\.3'; then
    python3 -m pip install --quiet rerun-sdk==0.36.3
fi
if ! dpkg -s mesa-vulkan-drivers >/dev/null 2>&1; then
    apt-get install -y mesa-vulkan-drivers || { apt-get update && apt-get install -y mesa-vulkan-drivers; }
fi
if [ -z "$rrd" ]; then
    rrd=target/screenshot.rrd
    cargo run --release -- run scenes/paper-balance.ron --ghost exact --save "$rrd"
fi
WGPU_BACKEND=vulkan timeout 300 rerun --headless --window-size 1280x800 --screenshot-to "$out" "$rrd"
echo "screenshot: $out"
