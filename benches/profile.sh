#!/usr/bin/env bash
# Where the emulated board's instructions go: runs SCENE with the firmware under QEMU, turns
# QEMU's log of executed blocks on (through its monitor) once the board has booted, then
# counts every executed instruction by function and by source line (benches/profile.py),
# per control step. QEMU runs one instruction a translation block (-singlestep), so each logged
# block is one instruction executed and the count is exact.
#
#   CUBLI_FIRMWARE=ELF bash benches/profile.sh [SCENE] [SECONDS] [FUNCTION]
#
# SCENE defaults to scenes/paper-balance.ron, SECONDS (simulated) to 0.5; FUNCTION limits the
# lines listed to one function's (a substring of its mangled name). CONTROLLER=NAME runs that
# controller instead of the scene's; TOP=N lists N lines (30). Last comes the count by function
# with what is inlined into it (llvm-symbolizer): a law's update whole. Needs qemu-system-arm,
# socat, llvm-objdump; the log is some 300 MB a simulated second, in a temporary folder.
set -euo pipefail
cd "$(dirname "$0")/.."
CUBLI=${CUBLI:-target/release/cubli}
: "${CUBLI_FIRMWARE:?set CUBLI_FIRMWARE to the firmware ELF}"
scene=${1:-scenes/paper-balance.ron}
seconds=${2:-0.5}
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
# The log starts 1.5 s into the run: after the boot's loops (the stack's paint, the clock's
# bounded waits), which logged would hold the board past the host's 2 s for the configuration.
cat > "$dir/qemu.sh" <<WRAP
#!/bin/sh
(sleep 1.5; echo "log exec,nochain" | socat - unix-connect:$dir/monitor.sock > /dev/null 2>&1) &
exec qemu-system-arm "\$@" -singlestep -monitor unix:$dir/monitor.sock,server,nowait -D $dir/exec.log
WRAP
chmod +x "$dir/qemu.sh"
CUBLI_QEMU="$dir/qemu.sh" "$CUBLI" run "$scene" ${CONTROLLER:+--controller "$CONTROLLER"} --pil "$CUBLI_FIRMWARE" --duration "$seconds" --no-rerun --json > "$dir/run.json"
llvm-objdump -d -l --no-show-raw-insn "$CUBLI_FIRMWARE" > "$dir/disassembly.txt" 2> /dev/null
RUN_JSON="$dir/run.json" ELF="$CUBLI_FIRMWARE" python3 benches/profile.py "$dir/disassembly.txt" "$dir/exec.log" ${3:+"$3"}
