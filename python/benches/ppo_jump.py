"""Stable-Baselines3's PPO learning the jump-up (JumpUp-v0, rapier-rigid, on the floor) on the
native vector env with VecNormalize (its reward normalised; the observation is already scaled),
trained with the curriculum and the shaping terms, evaluated on the task itself: from the face,
the reward unshaped, a deterministic policy. Prints, every EVAL_S of training, the evaluation's
return and how near the cube came to the edge balance and the corner, and at the end the
training time at which it first held the edge (within 5 deg of an edge balance for 0.5 s) and
the corner (within 5 deg of upright for 0.5 s).

    pip install "./python[sb3]"
    python python/benches/ppo_jump.py [SECONDS] [CURRICULUM] [EDGE] [CORNER] [OUT]

SECONDS of training (900 by default), CURRICULUM the share of episodes started along the
supervisor's jump (0.5), EDGE and CORNER the shaping weights of reward_edge (0.5) and
reward_corner (1); the policy is saved to
OUT.zip (runs/ppo-jump.zip) at each evaluation. Torch gets one thread, the cubes both cores.
"""

import os
import sys
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

import cubli  # noqa: F401  (registers the environments)
from cubli.sb3 import VecEnv

EVAL_S = 60.0
EPISODES = 4
HOLD_STEPS = 125  # 0.5 s of 4 ms steps
NEAR_DEG = 5.0


def held(errors):
    """Whether ``errors`` stay within NEAR_DEG for HOLD_STEPS steps in a row."""
    run = 0
    for e in errors:
        run = run + 1 if e < NEAR_DEG else 0
        if run >= HOLD_STEPS:
            return True
    return False


def evaluate(model, env):
    """Over EPISODES deterministic episodes from the face: the mean return, the least edge error
    and tilt (deg), whether the edge and the corner were held, the mean tilt over each
    episode's last second (deg) and how many episodes fell."""
    out = []
    for seed in range(EPISODES):
        obs, _ = env.reset(seed=seed)
        total, edge, tilt, done, terminated = 0.0, [], [], False, False
        while not done:
            obs, r, terminated, truncated, info = env.step(model.predict(obs, deterministic=True)[0])
            total += r
            edge.append(info["edge_error_deg"])
            tilt.append(info["tilt_deg"])
            done = terminated or truncated
        out.append((total, min(edge), min(tilt), held(edge), held(tilt), np.mean(tilt[-250:]), terminated))
    a = np.array(out, dtype=float)
    return {
        "return": a[:, 0].mean(),
        "edge": a[:, 1].min(),
        "corner": a[:, 2].min(),
        "edge held": bool(a[:, 3].any()),
        "corner held": bool(a[:, 4].any()),
        "last s tilt": a[:, 5].mean(),
        "fell": int(a[:, 6].sum()),
    }


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 900.0
    curriculum = float(sys.argv[2]) if len(sys.argv) > 2 else 0.5
    shaping = {
        "edge": float(sys.argv[3]) if len(sys.argv) > 3 else 0.5,
        "corner": float(sys.argv[4]) if len(sys.argv) > 4 else 1.0,
    }
    out = sys.argv[5] if len(sys.argv) > 5 else "runs/ppo-jump"
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    torch.set_num_threads(1)
    env = VecNormalize(
        VecEnv("cubli/JumpUp-v0", n_envs=32, seed=0, curriculum=curriculum, shaping=shaping), norm_obs=False
    )
    eval_env = gym.make("cubli/JumpUp-v0")
    first = {"edge": None, "corner": None}

    class Clock(BaseCallback):
        def _on_training_start(self):
            self.trained, self.since, self.evals = 0.0, time.perf_counter(), 0

        def _on_step(self):
            now = time.perf_counter()
            if self.trained + now - self.since < (self.evals + 1) * EVAL_S:
                return True
            self.trained += now - self.since
            self.evals += 1
            e = evaluate(self.model, eval_env)
            for name in ("edge", "corner"):
                if e[f"{name} held"] and first[name] is None:
                    first[name] = self.trained
            print(
                f"{self.trained:6.0f} s {self.num_timesteps:9d} steps: return {e['return']:6.1f}, "
                f"nearest edge {e['edge']:5.1f} deg, nearest corner {e['corner']:5.1f} deg, "
                f"edge held {e['edge held']}, corner held {e['corner held']}, "
                f"tilt over the last second {e['last s tilt']:5.1f} deg, fell {e['fell']} of {EPISODES}",
                flush=True,
            )
            # The policy so far, replaced whole: a run stopped early keeps its last.
            self.model.save(f"{out}.partial.zip")
            os.replace(f"{out}.partial.zip", f"{out}.zip")
            self.since = time.perf_counter()
            return self.trained < seconds

    model = PPO("MlpPolicy", env, n_steps=128, batch_size=512, seed=0, device="cpu")
    model.learn(total_timesteps=10**10, callback=Clock())
    sup = gym.make("cubli/JumpUp-v0")
    sup.reset(seed=0)
    total, done = 0.0, False
    while not done:
        _, r, terminated, truncated, _ = sup.step(sup.unwrapped.baseline_action())
        total += r
        done = terminated or truncated
    print(
        f"curriculum {curriculum}, shaping {shaping}: edge first held at "
        f"{first['edge'] if first['edge'] is None else round(first['edge'])} s, corner at "
        f"{first['corner'] if first['corner'] is None else round(first['corner'])} s of training; "
        f"the supervisor returns {total:.1f} through the same env"
    )


if __name__ == "__main__":
    main()
