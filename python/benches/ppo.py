"""Stable-Baselines3's default PPO on one core for a fixed wall-clock budget, side by side with
MuJoCo's InvertedPendulum-v5: how soon each environment's deterministic evaluation (10
episodes from seeds 1000 to 1009) comes within 5 % of its target, the environment's own
baseline controller's return over the same 10 starts (1000, the most an episode returns, for
InvertedPendulum-v5). Each case runs in a process of its own with one torch thread; the
evaluations stop the clock, so the budget is training time alone.

    pip install "./python[sb3]" "gymnasium[mujoco]"
    python python/benches/ppo.py [SECONDS] [CASE ...]

SECONDS is the budget (300 by default; evaluated every 20 s, the run ends at the first evaluation at or past it); a CASE is an environment id, with ``:unscaled`` for the
unscaled observation (``scaled=False``) and ``@SEED`` for PPO's seed (0 by default). Prints each
case's curve and a table; cases run two at a time (``PPO_JOBS`` sets how many).
"""

import multiprocessing
import os
import sys
import time

import gymnasium as gym
import numpy as np

DEFAULT_CASES = ["InvertedPendulum-v5", "cubli/Balance-v0", "cubli/Balance-v0@1", "cubli/Balance-v0:unscaled"]
EVAL_EVERY_S = 20.0
EVAL_SEEDS = range(1000, 1010)


def parse(case):
    name, _, seed = case.partition("@")
    env_id, _, form = name.partition(":")
    kwargs = {"scaled": False} if form == "unscaled" else {}
    return env_id, kwargs, int(seed or 0)


def episode(env, act):
    """The return of one episode from each evaluation seed under ``act(obs)``."""
    out = []
    for seed in EVAL_SEEDS:
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, r, terminated, truncated, _ = env.step(act(obs))
            total += float(r)
            done = terminated or truncated
        out.append(total)
    return np.array(out)


def run(case, seconds):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    import cubli  # noqa: F401  (registers the environments)

    torch.set_num_threads(1)
    env_id, kwargs, seed = parse(case)
    eval_env = gym.make(env_id, **kwargs)
    if env_id.startswith("cubli/"):
        target = episode(eval_env, lambda _: eval_env.unwrapped.baseline_action()).mean()
    else:
        target = float(eval_env.spec.max_episode_steps)
    curve = []

    class Clock(BaseCallback):
        """Evaluates every EVAL_EVERY_S of training time; stops the run at the budget."""

        def _on_training_start(self):
            self.trained, self.since = 0.0, time.perf_counter()

        def _on_step(self):
            now = time.perf_counter()
            if self.trained + now - self.since < (len(curve) + 1) * EVAL_EVERY_S:
                return True
            self.trained += now - self.since
            r = episode(eval_env, lambda o: self.model.predict(o, deterministic=True)[0])
            curve.append((self.trained, self.num_timesteps, r.mean(), r.std()))
            print(f"{case}: {self.trained:5.0f} s, {self.num_timesteps:7d} steps: {r.mean():7.1f} +- {r.std():5.1f}", flush=True)
            self.since = time.perf_counter()
            return self.trained < seconds

    env = make_vec_env(env_id, n_envs=1, seed=seed, env_kwargs=kwargs)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu")
    model.learn(total_timesteps=10**9, callback=Clock())
    return case, target, curve


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 300.0
    cases = sys.argv[2:] or DEFAULT_CASES
    jobs = int(os.environ.get("PPO_JOBS", "2"))
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        results = pool.starmap(run, [(c, seconds) for c in cases])
    print(f"\nSB3 PPO defaults, one core each, {seconds:.0f} s of training; evaluation: 10 deterministic episodes")
    print("| case | target (baseline) | first within 5 % | env steps then | final eval | env steps |")
    print("|---|---:|---:|---:|---:|---:|")
    for case, target, curve in results:
        hit = next(((t, n) for t, n, r, _ in curve if r >= 0.95 * target), None)
        t, n, r, sd = curve[-1]
        within = f"{hit[0]:.0f} s" if hit else f"not in {t:.0f} s"
        print(f"| {case} | {target:.1f} | {within} | {hit[1] if hit else '-'} | {r:.1f} +- {sd:.1f} | {n} |")


if __name__ == "__main__":
    main()
