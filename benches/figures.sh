#!/usr/bin/env bash
# Measures again the figures the manual quotes that depend on the code and the machine, and
# prints them as Markdown tables, each headed by the commit, the machine and the command, to
# paste over the old ones (docs/board.md, docs/python.md, README.md):
#   - instructions per control step on the emulated STM32F405 (needs CUBLI_FIRMWARE, QEMU),
#     the firmware's flash, RAM and deepest stack, its modelled cycles per instruction;
#   - the link's bytes per step and the lockstep rate they allow at 115 200 to 2 000 000 baud;
#   - every instruction the board executes a step, against its own count of its law (the link);
#   - wall time of one simulated second alone, with a controller process, with the board;
#   - wall time per simulated second of the turn, the fall, the backstepping law, the jump-up,
#     the walk, and the walk's picture (assets/walk-track.png);
#   - the hobby cube's firmware loop, its coasting variant and its sweep (docs/your-robot.md);
#   - the Python package's speed (python/benches/speed.py; needs the package installed);
#   - with --build: a fresh build's time, and the light build's (no viewer), each in a clean
#     target folder, the registry downloaded.
#
#   bash benches/figures.sh [--build]          (CUBLI=target/release/cubli, PYTHON=python3)
set -euo pipefail
cd "$(dirname "$0")/.."
CUBLI=${CUBLI:-target/release/cubli}
PYTHON=${PYTHON:-python3}
[ -x "$CUBLI" ] || { echo "build it first: cargo build --release" >&2; exit 1; }

commit=$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- src crates python firmware || echo "+changes")
cpu=$(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -1)
machine="$(nproc) cores, ${cpu:-unknown CPU}, $(uname -m)"
stamp() { echo; echo "_Measured at commit $commit on $machine, $(date -u +%Y-%m-%d): \`$*\`._"; echo; }

# Mean and largest instructions per control step of SCENE under CONTROLLER on the board, over
# DURATION seconds (1 by default), and their share of a 1 ms step at 168 MHz, one per cycle.
instructions() {
    "$CUBLI" run "$1" --controller "$2" --pil "$CUBLI_FIRMWARE" --duration "${3:-1}" --no-rerun --json 2> /dev/null |
        "$PYTHON" -c 'import json,sys; l=json.load(sys.stdin)["link"]; k=l["instructions_per_tick"]; m=l["ticks"]/l["tick_steps"]*k; mx=l["ticks_max"]*k; g=lambda x: "{:,.0f}".format(x).replace(",", " "); print(g(m) + " (" + g(mx) + "), {:.1f} %".format(100*m/168000))'
}

if [ -n "${CUBLI_FIRMWARE:-}" ]; then
    stamp bash benches/figures.sh
    echo "Instructions per control step on the emulated STM32F405 (instructions, emulated: QEMU"
    echo "counts instructions, not cycles), mean (largest), with the share of a 1 ms step they would"
    echo "take at 168 MHz and one cycle per instruction:"
    echo
    echo "| scene | fuzzy PID, exact centroid | PID | LQR | backstepping |"
    echo "|---|---:|---:|---:|---:|"
    for scene in paper-balance sensing-mahony sensing-multi-accel; do
        row="| $scene"
        for c in fuzzy-pid pid lqr nonlinear; do
            row="$row | $(instructions "scenes/$scene.ron" "$c")"
        done
        echo "$row |"
    done
    row="| push-catch (the recovery law in front), 1.5 s"
    for c in fuzzy-pid pid lqr nonlinear; do
        row="$row | $(instructions scenes/push-catch.ron "$c" 1.5)"
    done
    echo "$row |"
    # The law's update alone: the instructions inlined from it, counted from QEMU's exec log.
    if command -v llvm-symbolizer > /dev/null && command -v socat > /dev/null; then
        stamp bash benches/profile.sh scenes/paper-balance.ron 0.5
        lead="Each law's own update per control step (all three axes), instructions, emulated, on paper-balance (what is inlined from it, by its debug information): "
        for c in fuzzy-pid pid lqr; do
            n=$(CONTROLLER=$c TOP=1000 bash benches/profile.sh scenes/paper-balance.ron 0.5 2> /dev/null |
                sed -n 's/^ *\([0-9]*\) | <cubli_control::[a-z_]*::[A-Za-z]*<[^>]*> as cubli_control::Law<T>>::update$/\1/p' | head -1)
            printf '%s%s %s' "$lead" "$c" "${n:-?}"
            lead=", "
        done
        echo "."
    fi
    # Every instruction a step against the firmware's own count: the link.
    if command -v llvm-objdump > /dev/null && command -v socat > /dev/null; then
        stamp bash benches/link.sh
        bash benches/link.sh
    fi
    # Flash and static RAM from the ELF's sections (binutils' size reads any ELF); the stack
    # from the board's own report, the deepest over a run of each law with the estimator.
    stamp bash benches/figures.sh
    size -A "$CUBLI_FIRMWARE" | "$PYTHON" -c '
import sys
s = {l.split()[0]: int(l.split()[1]) for l in sys.stdin if l.startswith(".")}
flash = s[".vector_table"] + s[".text"] + s[".rodata"] + s.get(".data", 0)
ram = s.get(".data", 0) + s.get(".bss", 0) + s.get(".uninit", 0)
g = lambda x: "{:,}".format(x).replace(",", " ")
print(f"Flash {g(flash)} bytes ({100 * flash / 2**20:.1f} % of 1 MB); static RAM {g(ram)} bytes;", end=" ")'
    deepest=0
    for c in fuzzy-pid pid lqr nonlinear; do
        for scene in paper-balance sensing-mahony push-catch; do
            b=$("$CUBLI" run "scenes/$scene.ron" --controller "$c" --pil "$CUBLI_FIRMWARE" --duration 1 --no-rerun --json 2> /dev/null |
                "$PYTHON" -c 'import json,sys; print(json.load(sys.stdin)["link"].get("stack_bytes") or 0)')
            [ "$b" -gt "$deepest" ] && deepest=$b
        done
    done
    echo "the stack at its deepest $deepest bytes of the 128 kB SRAM (over 1 s of paper-balance, sensing-mahony and push-catch with each law)."
    stamp python3 benches/cpi.py "\$CUBLI_FIRMWARE"
    "$PYTHON" benches/cpi.py "$CUBLI_FIRMWARE"
else
    echo "(CUBLI_FIRMWARE is not set: the board's figures are skipped)" >&2
fi

# Instructions per physics step of the plants on the floor (the cube resting on a face, four
# contacts): callgrind's count over 1.2 s of floor-fall less 0.2 s, over the 1000 steps.
if command -v valgrind > /dev/null; then
    stamp "valgrind --tool=callgrind \$CUBLI run SCENE --duration 1.2 (less 0.2), floor-fall.ron"
    echo "| plant, substeps | instructions per physics step on the floor |"
    echo "|---|---:|"
    floor_cost() {
        local scene
        scene=$(mktemp --suffix=.ron)
        sed "s/^    plant: .*/    plant: $1,/; s/^    substeps: .*/    substeps: $2,/" scenes/floor-fall.ron > "$scene"
        local n=()
        for d in 0.2 1.2; do
            n+=("$(valgrind --tool=callgrind --callgrind-out-file=/dev/null "$CUBLI" run "$scene" --duration "$d" --no-rerun 2>&1 > /dev/null |
                sed -n 's/.*Collected : \([0-9]*\).*/\1/p')")
        done
        rm -f "$scene"
        echo "| $3, $2 | $(( (n[1] - n[0]) / 1000 )) |"
    }
    floor_cost Rapier 4 "rapier (impulse-joint bodies)"
    for n in 4 2 1; do floor_cost RapierRigid "$n" "rapier-rigid (one body)"; done
    for n in 4 2 1; do floor_cost Exact "$n" "exact (its own contacts)"; done
fi

# The link's budget at 8N1 from the protocol's frame sizes (frame.rs, message/mod.rs).
stamp bash benches/figures.sh
"$PYTHON" - <<'EOF'
import re
sources = open("crates/cubli-protocol/src/frame.rs").read() + open("crates/cubli-protocol/src/message/mod.rs").read()
def const(block, name):
    at = sources.index(block)
    return int(re.search(rf"pub const {name}: usize = (\d+);", sources[at:]).group(1))
wrap = const("pub const HEADER", "HEADER") + const("pub const TRAILER", "TRAILER")
step = lambda name: const("impl Step {", name)
reply = lambda name: const("impl Reply {", name)
rows = [
    ("the measured state", step("STATE"), 0),
    ("the IMU reading with its specific force", step("IMU") + step("FORCE"), reply("READ")),
    ("the IMU reading, gyro only", step("IMU"), reply("READ")),
    ("the sensors' counts, one IMU", step("COUNTS") + step("IMU_COUNTS"), reply("READ")),
    ("the sensors' counts, six IMUs", step("COUNTS") + 6 * step("IMU_COUNTS"), reply("READ")),
]
bauds = (115_200, 921_600, 2_000_000)
group = lambda n: f"{n:,}".replace(",", " ")
print("Bytes a step (its frame and the reply, each with 12 bytes of header and CRC) and, at each")
print("rate, the time on the line (8N1, 10 bits a byte) and the largest lockstep rate it allows;")
print("the computation and any USB latency come on top:")
print()
print("| input | telemetry | step + reply, bytes | " + " | ".join(f"{group(b)} baud" for b in bauds) + " |")
print("|---|---|---:|" + "---:|" * len(bauds))
for name, s, read in rows:
    for telemetry in (True, False):
        r = reply("COMMAND") + read + (reply("TELEMETRY") if telemetry else 0)
        total = s + r + 2 * wrap
        bits = 10 * total
        cells = " | ".join(f"{1e3 * bits / b:.2f} ms, {group(b // bits)}/s" for b in bauds)
        print(f"| {name} | {'yes' if telemetry else 'no'} | {s + wrap} + {r + wrap} = {total} | {cells} |")
EOF

# Wall seconds of 1 s of paper-balance on the exact plant, best of three.
wall() {
    local best=""
    for _ in 1 2 3; do
        local s e
        s=$(date +%s.%N)
        "$CUBLI" run scenes/paper-balance.ron --plant exact --duration 1 --no-rerun "$@" > /dev/null 2>&1
        e=$(date +%s.%N)
        best=$(echo "$s $e ${best:-1e9}" | awk '{d = $2 - $1; print (d < $3 ? d : $3)}')
    done
    printf "%.3f s" "$best"
}
stamp bash benches/figures.sh
echo "| 1 s of paper-balance (exact plant) | wall time, best of 3 |"
echo "|---|---:|"
echo "| the simulator's controller | $(wall) |"
echo "| the Python reference client over a pipe | $(wall --controller-process "python3 crates/cubli-protocol/clients/pd_client.py") |"
if [ -n "${CUBLI_FIRMWARE:-}" ]; then
    echo "| the emulated board | $(wall --pil "$CUBLI_FIRMWARE") |"
fi

# Wall time per simulated second of the moves beyond balancing in place (docs/floor.md), each
# over its scene's own duration, best of three.
per_second() {
    local scene=$1 duration=$2
    shift 2
    local best=""
    for _ in 1 2 3; do
        local s e
        s=$(date +%s.%N)
        "$CUBLI" run "$scene" --duration "$duration" --no-rerun "$@" > /dev/null 2>&1
        e=$(date +%s.%N)
        best=$(echo "$s $e ${best:-1e9}" | awk '{d = $2 - $1; print (d < $3 ? d : $3)}')
    done
    echo "$best $duration" | awk '{printf "%.1f ms", 1e3 * $1 / $2}'
}
stamp bash benches/figures.sh
echo "| mode, scene | plant | wall time per simulated second, best of 3 |"
echo "|---|---|---:|"
echo "| turn, turn.ron (5 s) | rapier | $(per_second scenes/turn.ron 5) |"
echo "| backstepping, paper-balance.ron --controller nonlinear (1 s) | rapier | $(per_second scenes/paper-balance.ron 1 --controller nonlinear) |"
echo "| fall onto an edge, fall-to-edge.ron (3 s) | rapier | $(per_second scenes/fall-to-edge.ron 3) |"
echo "| fall onto an edge, fall-to-edge.ron (3 s) | rapier-rigid | $(per_second scenes/fall-to-edge.ron 3 --plant rapier-rigid) |"
echo "| jump-up, jump-up-10a.ron (6 s) | rapier | $(per_second scenes/jump-up-10a.ron 6) |"
echo "| jump-up, jump-up-10a.ron (6 s) | rapier-rigid | $(per_second scenes/jump-up-10a.ron 6 --plant rapier-rigid) |"
echo "| walk, walk.ron (9.5 s) | rapier | $(per_second scenes/walk.ron 9.5) |"
echo "| walk, walk.ron (9.5 s) | rapier-rigid | $(per_second scenes/walk.ron 9.5 --plant rapier-rigid) |"

# The square walk's track over the floor (docs/floor.md's picture).
walk_dir=$(mktemp -d)
"$CUBLI" run scenes/walk.ron --no-rerun --csv "$walk_dir/walk.csv" > /dev/null
"$CUBLI" plot "$walk_dir/walk.csv" --out "$walk_dir" --scene scenes/walk.ron > /dev/null
cp "$walk_dir/walk-floor.png" assets/walk-track.png
rm -rf "$walk_dir"
echo "(assets/walk-track.png drawn again)"

# The hobby cube's firmware loop on the sensors' counts (docs/your-robot.md).
client='python3 crates/cubli-protocol/clients/counts_client.py'
stamp "$CUBLI" run scenes/hobby-cube.ron --set initial.held_s=1.0 --controller-process "'$client'" --input counts
"$CUBLI" run scenes/hobby-cube.ron --no-rerun --set initial.held_s=1.0 --controller-process "$client" --input counts 2> /dev/null | sed 's/^/    /'
for coast in 0 1; do
    echo "    COAST_WHEN_SATURATED=$coast, from 6 deg:"
    COAST_WHEN_SATURATED=$coast "$CUBLI" run scenes/hobby-cube.ron --no-rerun --set initial.held_s=1.0 \
        --set 'initial.attitude_deg=(6.0, 0.0, 0.0)' --controller-process "$client" --input counts 2> /dev/null |
        grep -E '^(fell|goal)' | sed 's/^/    /'
done
hobby_dir=$(mktemp -d)
"$CUBLI" sweep scenes/sweeps/hobby-start.ron --out "$hobby_dir" --set initial.held_s=1.0 \
    --controller-process "$client" --input counts 2> /dev/null | grep -E '^\| [0-9]'
rm -rf "$hobby_dir"

if "$PYTHON" -c "import cubli" 2> /dev/null; then
    stamp "$PYTHON" python/benches/speed.py
    "$PYTHON" python/benches/speed.py
else
    echo "(the Python package is not installed for $PYTHON: its speed is skipped)" >&2
fi

if [ "${1:-}" = "--build" ]; then
    dir=$(mktemp -d)
    trap 'rm -rf "$dir"' EXIT
    start=$(date +%s)
    CARGO_TARGET_DIR="$dir" cargo build --release --locked > /dev/null 2>&1
    built=$(( $(date +%s) - start ))
    stamp "CARGO_TARGET_DIR=\$(mktemp -d) cargo build --release --locked"
    echo "A fresh build, the registry downloaded: $((built / 60)) min $((built % 60)) s."
    rm -rf "${dir:?}"/*
    start=$(date +%s)
    CARGO_TARGET_DIR="$dir" cargo build --release --locked --no-default-features > /dev/null 2>&1
    built=$(( $(date +%s) - start ))
    stamp "CARGO_TARGET_DIR=\$(mktemp -d) cargo build --release --locked --no-default-features"
    echo "A fresh light build (no viewer), the registry downloaded: $((built / 60)) min $((built % 60)) s."
fi
