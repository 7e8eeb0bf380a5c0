#!/usr/bin/env bash
# The board's link against its law: for each scene of the PIL tests, every instruction the
# emulated STM32F405 executes a control step (benches/profile.sh: QEMU one instruction a block,
# exact), the firmware's own count of its computation, and the difference, the link (receiving
# and checking the step frame, decoding it, encoding and sending the reply, the stack's reading).
#
#   CUBLI_FIRMWARE=ELF bash benches/link.sh          (CUBLI=target/release/cubli)
set -euo pipefail
cd "$(dirname "$0")/.."
: "${CUBLI_FIRMWARE:?set CUBLI_FIRMWARE to the firmware ELF}"
echo "| scene | every instruction a step | the firmware's own count | the link |"
echo "|---|---:|---:|---:|"
for scene in paper-balance sensing-mahony sensing-multi-accel push-catch; do
    out=$(TOP=0 bash benches/profile.sh "scenes/$scene.ron" 1.0 2> /dev/null)
    all=$(sed -n 's/.* \([0-9]*\) instructions a step in all.*/\1/p' <<< "$out")
    own=$(sed -n "s/.*own count of its computation \([0-9]*\) a step.*/\1/p" <<< "$out")
    link=$(sed -n 's/.*the link, the rest: \([0-9-]*\).*/\1/p' <<< "$out")
    echo "| $scene | $all | $own | $link |"
done
