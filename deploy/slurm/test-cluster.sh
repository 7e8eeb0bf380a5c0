#!/usr/bin/env bash
# A real Slurm cluster for the tests: one node with this machine's CPUs, its state, spool, logs
# and munge key in a temporary folder, its daemons (munged, slurmctld, slurmd) started here
# and stopped by their process ids on every exit. On it, deploy/slurm/sweep.sbatch runs a
# shipped sweep as job arrays, and each check compares `cubli merge` of the shards byte for
# byte with the same sweep run locally with --jobs 2:
#   1. a 4-task array, waited for with sbatch --wait;
#   2. one task cancelled mid-run, then requeued (scontrol requeue): it resumes its shard;
#   3. one task cancelled mid-run, then submitted again alone (sbatch --array=1, the same
#      arguments): it resumes its shard, which the recorded array keeps;
#   4. a task that fails (a sweep path that does not exist): merge refuses, naming the
#      missing trials;
#   5. two tasks given the same shard at once: one is refused (the folder's lock) or finds
#      nothing left to do; the merge holds every trial once.
# Needs slurm-wlm and munge (Debian) and root. Usage: deploy/slurm/test-cluster.sh
# (CUBLI=path/to/cubli, SWEEP=sweep.ron, LIMIT=seconds per wait, KEEP=1 to keep the folder).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
CUBLI=${CUBLI:-$ROOT/target/release/cubli}
SWEEP=${SWEEP:-$ROOT/scenes/sweeps/noise-delay.ron}
SCRIPT=$ROOT/deploy/slurm/sweep.sbatch
LIMIT=${LIMIT:-300}
WORK=$(mktemp -d "${TMPDIR:-/tmp}/cubli-slurm.XXXXXX")
DAEMONS=""

say() { echo "test-cluster: [${SECONDS} s] $*"; }
fail() {
    say "FAIL: $*" >&2
    exit 1
}

stop() {
    local rc=$?
    trap - EXIT
    if [ -n "$DAEMONS" ]; then
        scancel --full --quiet --user "$(id -un)" 2>/dev/null || true
        for pid in $DAEMONS; do kill "$pid" 2>/dev/null || true; done
        for pid in $DAEMONS; do wait "$pid" 2>/dev/null || true; done
    fi
    if [ "$rc" -ne 0 ]; then
        for f in "$WORK"/log/*; do
            [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }
        done >&2
    fi
    if [ -z "${KEEP:-}" ]; then rm -rf "$WORK"; else say "kept $WORK"; fi
    exit "$rc"
}
trap stop EXIT

command -v slurmctld >/dev/null || fail "slurmctld not found (apt-get install slurm-wlm munge)"
[ -x "$CUBLI" ] || fail "$CUBLI is not built (cargo build --release)"
[ "$(id -u)" -eq 0 ] || fail "the test cluster runs its daemons as root"

free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

mkdir -p "$WORK"/{state,spool,log,munge}
NODE=$(hostname -s)
dd if=/dev/urandom of="$WORK/munge/munge.key" bs=1024 count=1 2>/dev/null
chmod 600 "$WORK/munge/munge.key"
cat > "$WORK/slurm.conf" <<EOF
ClusterName=cubli-test
SlurmctldHost=$NODE
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$WORK/munge/munge.socket
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/log/slurmctld.log
SlurmdLogFile=$WORK/log/slurmd.log
SchedulerType=sched/builtin
ReturnToService=2
JobRequeue=1
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$NODE CPUs=$(nproc) State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$WORK/slurm.conf

munged --foreground --force --key-file="$WORK/munge/munge.key" \
    --socket="$WORK/munge/munge.socket" --pid-file="$WORK/munge/munged.pid" \
    --seed-file="$WORK/munge/seed" --log-file="$WORK/log/munged.log" \
    > "$WORK/log/munged.out" 2>&1 &
DAEMONS="$!"
for _ in $(seq 50); do [ -S "$WORK/munge/munge.socket" ] && break; sleep 0.1; done
[ -S "$WORK/munge/munge.socket" ] || fail "munged did not start"
slurmctld -D -c > "$WORK/log/slurmctld.out" 2>&1 &
DAEMONS="$DAEMONS $!"
slurmd -D > "$WORK/log/slurmd.out" 2>&1 &
DAEMONS="$DAEMONS $!"
for _ in $(seq 120); do
    [ "$(sinfo -h -o %T 2>/dev/null)" = idle ] && break
    sleep 0.5
done
[ "$(sinfo -h -o %T 2>/dev/null)" = idle ] || fail "the node did not come up idle"
say "cluster up: $(sinfo -h -o '%P %D node, %c CPUs, %T')"

say "the local reference: $SWEEP with --jobs 2"
"$CUBLI" sweep "$SWEEP" --jobs 2 --out "$WORK/local" > /dev/null 2> "$WORK/log/local.err"
ROWS=$(wc -l < "$WORK/local/trials.csv")

submit() {
    sbatch --parsable --cpus-per-task=1 --output="$WORK/log/%A_%a.log" \
        --export=ALL,CUBLI="$CUBLI" "$@"
}

wait_job() {
    local job=$1
    for _ in $(seq "$LIMIT"); do
        [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && return 0
        sleep 1
    done
    fail "job $job still queued or running after $LIMIT s"
}

# Waits until task $1 runs and has written a row or two, then cancels it.
cancel_mid_run() {
    local task=$1 out=$2
    for _ in $(seq $((LIMIT * 10))); do
        [ "$(squeue -h -j "$task" -o %T 2>/dev/null)" = RUNNING ] \
            && [ -f "$out/trials.csv" ] && [ "$(wc -l < "$out/trials.csv")" -ge 2 ] && break
        sleep 0.1
    done
    scancel "$task"
}

# Merges the shards in $1 and compares the rows with the local sweep's.
merged_equals_local() {
    local out=$1
    "$CUBLI" merge "$out"/shard-* --out "$out/all" > /dev/null 2> "$WORK/log/merge.err" \
        || fail "merge of $out: $(cat "$WORK/log/merge.err")"
    cmp -s "$out/all/trials.csv" "$WORK/local/trials.csv" \
        || fail "$out: the merged rows differ from the local sweep's"
}

say "1. a 4-task array, sbatch --wait"
timeout "$LIMIT" sbatch --wait --quiet --array=0-3 --cpus-per-task=1 \
    --output="$WORK/log/%A_%a.log" --export=ALL,CUBLI="$CUBLI" \
    "$SCRIPT" "$SWEEP" "$WORK/one" || fail "the array failed"
merged_equals_local "$WORK/one"
say "   merged rows equal the local sweep's ($ROWS lines)"

for how in requeue resubmit; do
    n=$([ "$how" = requeue ] && echo 2 || echo 3)
    out="$WORK/$how"
    say "$n. task 1 cancelled mid-run, then $([ "$how" = requeue ] && echo requeued || echo 'submitted again alone')"
    job=$(submit --array=0-3 "$SCRIPT" "$SWEEP" "$out")
    cancel_mid_run "${job}_1" "$out/shard-1"
    wait_job "$job"
    left=$(wc -l < "$out/shard-1/trials.csv")
    full=$(wc -l < "$WORK/one/shard-1/trials.csv")
    say "   shard 1 held $left of $full lines when cancelled"
    [ "$left" -lt "$full" ] || fail "task 1 finished before it was cancelled"
    if [ "$how" = requeue ]; then
        scontrol requeue "${job}_1"
        # A requeued job waits two minutes before it may start; let it start now.
        scontrol update JobId="${job}_1" StartTime=now
        wait_job "$job"
    else
        wait_job "$(submit --array=1 "$SCRIPT" "$SWEEP" "$out")"
    fi
    merged_equals_local "$out"
    say "   it resumed shard 1; merged rows equal the local sweep's"
done

say "4. a task that fails: shard 2 submitted with a sweep path that does not exist"
out="$WORK/failing"
cp -r "$WORK/one" "$out"
rm -rf "$out/shard-2" "$out/all"
if timeout "$LIMIT" sbatch --wait --quiet --array=2 --cpus-per-task=1 \
    --output="$WORK/log/%A_%a.log" --export=ALL,CUBLI="$CUBLI" \
    "$SCRIPT" "$WORK/no-such-sweep.ron" "$out"; then
    fail "the task with a missing sweep file succeeded"
fi
if "$CUBLI" merge "$out"/shard-* --out "$out/all" > /dev/null 2> "$WORK/log/merge.err"; then
    fail "merge accepted a missing shard"
fi
grep -q "trials are missing (the first:" "$WORK/log/merge.err" \
    || fail "merge did not name the missing trials: $(cat "$WORK/log/merge.err")"
say "   merge refused: $(cut -c1-100 "$WORK/log/merge.err")"

say "5. two tasks given shard 1 at once"
out="$WORK/twice"
job=$(submit --array=0-3 "$SCRIPT" "$SWEEP" "$out")
# The array is recorded by its first task to start; the lone task comes after that.
for _ in $(seq $((LIMIT * 10))); do [ -f "$out/array" ] && break; sleep 0.1; done
again=$(submit --array=1 "$SCRIPT" "$SWEEP" "$out")
wait_job "$job"
wait_job "$again"
merged_equals_local "$out"
if grep -q "in use by another sweep" "$WORK/log/${again}_1.log" "$WORK/log/${job}_1.log"; then
    say "   one of the two was refused: the folder was in use; merged rows equal the local sweep's"
else
    say "   the later one resumed the finished shard with nothing left to run; merged rows equal the local sweep's"
fi

say "all checks passed"
