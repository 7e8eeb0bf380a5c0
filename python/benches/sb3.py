"""PPO's wall-clock throughput (env steps per second of learning, SB3's default PPO, one
process) on cubli.sb3.VecEnv against make_vec_env(..., DummyVecEnv) over single envs, at 8,
64 and 256 environments, and the share of the time spent stepping the envs.

    target/sb3-venv/bin/python python/benches/sb3.py [STEPS]   (STEPS per case, 65536 by default)
"""
import sys
import time

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

import cubli  # noqa: F401
from cubli.sb3 import VecEnv

STEPS = int(sys.argv[1]) if len(sys.argv) > 1 else 65536


def stepping_rate(env, n):
    """Env steps per second under random actions alone."""
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(n,) + env.action_space.shape).astype(np.float32)
    steps = max(1, 4096 // n)
    start = time.perf_counter()
    for _ in range(steps):
        env.step(actions)
    return steps * n / (time.perf_counter() - start)


print("| envs | adapter | PPO steps/s | stepping alone, steps/s | stepping's share of PPO's time |")
print("|---:|---|---:|---:|---:|")
for n in (8, 64, 256):
    for name, make in (
        ("cubli.sb3.VecEnv", lambda n=n: VecEnv("cubli/Balance-v0", n_envs=n, seed=0)),
        ("DummyVecEnv", lambda n=n: make_vec_env("cubli/Balance-v0", n_envs=n, seed=0, vec_env_cls=DummyVecEnv)),
    ):
        env = make()
        rate = stepping_rate(env, n)
        model = PPO("MlpPolicy", env, n_steps=max(16, 2048 // n), batch_size=64, seed=0, device="cpu")
        start = time.perf_counter()
        model.learn(STEPS)
        ppo = STEPS / (time.perf_counter() - start)
        print(f"| {n} | {name} | {ppo:,.0f} | {rate:,.0f} | {100 * ppo / rate:.0f} % |", flush=True)
        env.close()
