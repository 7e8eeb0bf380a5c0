#!/usr/bin/env bash
# Writes every output a user sees into DIR, so that two builds can be compared byte for byte:
#   bash benches/outputs.sh before      (build A)
#   bash benches/outputs.sh after       (build B)
#   diff -r before after
# What is written: for every shipped scene, `run`'s CSV, JSON, stdout and stderr and `check`'s
# print; `compare` and `crosscheck` of paper-balance; a coarse sweep's trials.csv, report and
# pictures; a short limit search; the Python package's run arrays and environment steps (as
# SHA-256 of their bytes). Wall times are the one thing that differs between runs: they are
# blanked (JSON keys naming "wall" or "second", "in N s" in messages).
#   CUBLI=target/release/cubli, PYTHON=python3 (with the package installed)
set -euo pipefail
cd "$(dirname "$0")/.."
CUBLI=${CUBLI:-target/release/cubli}
PYTHON=${PYTHON:-python3}
out=${1:?usage: bash benches/outputs.sh DIR}
[ -x "$CUBLI" ] || { echo "build it first: cargo build --release" >&2; exit 1; }
mkdir -p "$out"/{run,check,sweep,limit}

# JSON with every wall-clock field blanked.
steady() { "$PYTHON" -c '
import json, sys
def blank(v):
    if isinstance(v, dict):
        return {k: (None if "wall" in k or "second" in k else blank(x)) for k, x in v.items()}
    if isinstance(v, list):
        return [blank(x) for x in v]
    return v
print(json.dumps(blank(json.load(sys.stdin)), indent=1))'; }

for scene in scenes/*.ron scenes/gym/*.ron; do
    name=$(basename "$scene" .ron)
    [ "$(dirname "$scene")" = scenes/gym ] && name="gym-$name"
    "$CUBLI" run "$scene" --no-rerun --csv "$out/run/$name.csv" > "$out/run/$name.stdout" \
        2> "$out/run/$name.stderr" || echo "exit $?" >> "$out/run/$name.stderr"
    "$CUBLI" run "$scene" --no-rerun --json 2> /dev/null | steady > "$out/run/$name.json" || true
    "$CUBLI" check "$scene" > "$out/check/$name.txt" 2>&1 || echo "exit $?" >> "$out/check/$name.txt"
done

"$CUBLI" compare scenes/paper-balance.ron > "$out/compare.md" 2>&1
"$CUBLI" crosscheck scenes/push-once.ron --no-rerun --csv "$out/crosscheck.csv" > "$out/crosscheck.txt" 2>&1
sed -i "s|$out/||g" "$out"/run/*.stdout "$out"/run/*.json "$out"/crosscheck.txt
"$CUBLI" surface > "$out/surface.txt" 2>&1 || true

"$CUBLI" sweep scenes/sweeps/noise-delay.ron --out "$out/sweep/noise-delay" \
    > /dev/null 2> "$out/sweep/noise-delay.stderr" || echo "exit $?" >> "$out/sweep/noise-delay.stderr"
steady < "$out/sweep/noise-delay/summary.json" > "$out/sweep/noise-delay.summary.json"
rm "$out"/sweep/noise-delay/{summary.json,sweep.lock,timing.json}
sed -i "s|$out/||g; /trials\/s\|in [0-9.]* s/d" "$out/sweep/noise-delay.stderr"

"$CUBLI" limit scenes/sweeps/push-limit.ron --directions 0,90 --pieces 4 --tolerance 0.5 \
    --out "$out/limit/push-limit.json" > "$out/limit/stdout" 2>&1 || echo "exit $?" >> "$out/limit/stdout"
sed -i "s|$out/||g; s/, [0-9.]* s)/, _ s)/; s/in [0-9.]* s/in _ s/g" "$out/limit/stdout"

"$PYTHON" - "$out/python.txt" <<'EOF'
import hashlib, sys
import numpy as np, gymnasium as gym
import cubli
lines = []
def digest(name, a):
    a = np.ascontiguousarray(a)
    lines.append(f"{name} {a.dtype} {a.shape} {hashlib.sha256(a.tobytes()).hexdigest()}")
for scene in ["scenes/paper-balance.ron", "scenes/push-once.ron", "scenes/jump-up.ron"]:
    r = cubli.run(scene)
    for k in sorted(r.trajectory):
        digest(f"run {scene} {k}", r.trajectory[k])
for env_id in ["cubli/Balance-v0", "cubli/EdgeBalance-v0", "cubli/JumpUp-v0"]:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(3)
    rows, rewards = [obs], []
    for _ in range(200):
        obs, rew, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        rows.append(obs); rewards.append(rew)
        if term or trunc:
            obs, _ = env.reset()
            rows.append(obs)
    digest(f"env {env_id} obs", np.array(rows)); digest(f"env {env_id} reward", np.array(rewards))
    vec = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    if True:
        obs, _ = vec.reset(seed=5)
        rows = [obs]
        for _ in range(100):
            obs, rew, term, trunc, _ = vec.step(rng.uniform(-1, 1, vec.action_space.shape))
            rows.append(obs); rows.append(rew[:, None])
        digest(f"vec {env_id}", np.concatenate([r.reshape(4, -1) for r in rows], axis=1))
open(sys.argv[1], "w").write("\n".join(lines) + "\n")
EOF
echo "outputs written to $out"
