#!/usr/bin/env bash
# Renders a sweep's report.html in headless Chromium to a PNG: what a user sees when opening
# the report copied home from a cluster (it needs no network).
#
#   tests/render-report.sh [SWEEP_DIR] [OUT.png]
#
# Without SWEEP_DIR it runs scenes/sweeps/noise-delay.ron first. Installs Debian's Chromium
# when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-}
out=${2:-target/report.png}

if ! command -v chromium >/dev/null; then
    apt-get install -y chromium || { apt-get update && apt-get install -y chromium; }
fi
if [ -z "$dir" ]; then
    dir=target/report-sweep
    rm -rf "$dir"
    cargo run --release -- sweep scenes/sweeps/noise-delay.ron --out "$dir"
fi
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
timeout 120 chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$profile" --window-size=1200,2400 --screenshot="$(realpath -m "$out")" \
    "file://$(realpath "$dir/report.html")"
echo "report: $out"
