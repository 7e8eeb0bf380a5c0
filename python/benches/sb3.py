"""PPO's wall-clock throughput (env steps per second of learning, SB3's default PPO, one
process) on cubli.sb3.VecEnv against make_vec_env(..., DummyVecEnv) over single envs, at 8,
64 and 256 environments, and where the time goes: stepping the envs (their stepping rate alone
against PPO's), collecting rollouts (the envs and the policy's forward passes) and PPO's
gradient updates. Torch gets one thread.

    target/sb3-venv/bin/python python/benches/sb3.py [STEPS]   (STEPS per case, 65536 by default)
"""
import sys
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

import cubli  # noqa: F401
from cubli.sb3 import VecEnv

STEPS = int(sys.argv[1]) if len(sys.argv) > 1 else 65536
torch.set_num_threads(1)


def stepping_rate(env, n):
    """Env steps per second under random actions alone."""
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(n,) + env.action_space.shape).astype(np.float32)
    steps = max(1, 4096 // n)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    return steps * n / (time.perf_counter() - start)


class Phases(BaseCallback):
    """Wall time spent collecting rollouts (env steps and the policy's forward passes); the
    rest of learn() is PPO's gradient updates."""

    def _on_training_start(self):
        self.collecting = 0.0

    def _on_rollout_start(self):
        self.start = time.perf_counter()

    def _on_rollout_end(self):
        self.collecting += time.perf_counter() - self.start

    def _on_step(self):
        return True


print("| envs | adapter | PPO steps/s | stepping alone, steps/s | time stepping the envs | collecting rollouts (envs and policy) | gradient updates |")
print("|---:|---|---:|---:|---:|---:|---:|")
for n in (8, 64, 256):
    for name, make in (
        ("cubli.sb3.VecEnv", lambda n=n: VecEnv("cubli/Balance-v0", n_envs=n, seed=0)),
        ("DummyVecEnv", lambda n=n: make_vec_env("cubli/Balance-v0", n_envs=n, seed=0, vec_env_cls=DummyVecEnv)),
    ):
        env = make()
        rate = stepping_rate(env, n)
        model = PPO("MlpPolicy", env, n_steps=max(16, 2048 // n), batch_size=64, seed=0, device="cpu")
        phases = Phases()
        start = time.perf_counter()
        model.learn(STEPS, callback=phases)
        total = time.perf_counter() - start
        ppo = model.num_timesteps / total
        stepping = 100 * ppo / rate
        collecting = 100 * phases.collecting / total
        print(
            f"| {n} | {name} | {ppo:,.0f} | {rate:,.0f} | {stepping:.0f} % | {collecting:.0f} % | {100 - collecting:.0f} % |",
            flush=True,
        )
        env.close()
