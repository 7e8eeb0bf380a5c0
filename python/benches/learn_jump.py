"""A short search on JumpUp-v0 (rapier-rigid, on the floor, with contact): augmented random
search over a linear policy with a bias on the relative, scaled observation, the six channels
(three volts, three brakes) clipped to [-1, 1]. Prints the mean return of 16 episodes from the
face (1000 steps, 4 s) every few iterations, beside the zero policy's and the supervisor's
through the same env. Not a test: it shows what a minute or two of search reaches.

    python python/benches/learn_jump.py [SECONDS]
"""

import sys
import time

import gymnasium as gym
import numpy as np

import cubli  # noqa: F401  (registers the environments)

STEPS = 1000


def returns(env, policies):
    """One episode per policy (policy k drives sub-env k), (W, b) pairs stacked."""
    w, b = policies
    obs, _ = env.reset(seed=0)
    total = np.zeros(env.num_envs)
    alive = np.ones(env.num_envs, dtype=bool)
    for _ in range(STEPS):
        act = np.clip(np.einsum("kij,kj->ki", w, obs) + b, -1.0, 1.0).astype(np.float32)
        obs, r, term, trunc, _ = env.step(act)
        total += np.where(alive, r, 0.0)
        alive &= ~(term | trunc)
        if not alive.any():
            break
    return total


def baseline(env):
    env.reset(seed=0)
    total = np.zeros(env.num_envs)
    for _ in range(STEPS):
        _, r, _, _, _ = env.step(env.baseline_actions())
        total += r
    return total


def main():
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 120.0
    directions, top, step, noise = 16, 8, 0.02, 0.05
    env = gym.make_vec("cubli/JumpUp-v0", num_envs=2 * directions, relative=True, max_episode_steps=STEPS, with_info=False)
    rng = np.random.default_rng(0)
    w, b = np.zeros((6, 9)), np.zeros(6)
    zero = returns(env, (np.zeros((env.num_envs, 6, 9)), np.zeros((env.num_envs, 6)))).mean()
    sup = baseline(gym.make_vec("cubli/JumpUp-v0", num_envs=2, max_episode_steps=STEPS)).mean()
    print(f"zero policy {zero:.1f}; supervisor {sup:.1f} (1000 steps, 4 s)", flush=True)
    start, it, best = time.perf_counter(), 0, -np.inf
    while time.perf_counter() - start < seconds:
        dw = rng.standard_normal((directions, 6, 9))
        db = rng.standard_normal((directions, 6))
        policies = (np.concatenate([w + noise * dw, w - noise * dw]), np.concatenate([b + noise * db, b - noise * db]))
        r = returns(env, policies)
        plus, minus = r[:directions], r[directions:]
        order = np.argsort(-np.maximum(plus, minus))[:top]
        sd = np.concatenate([plus[order], minus[order]]).std() + 1e-8
        gain = step / (top * sd)
        w = w + gain * np.einsum("k,kij->ij", plus[order] - minus[order], dw[order])
        b = b + gain * np.einsum("k,ki->i", plus[order] - minus[order], db[order])
        it += 1
        if it % 5 == 0:
            now = returns(env, (np.repeat(w[None], env.num_envs, 0), np.repeat(b[None], env.num_envs, 0))).mean()
            best = max(best, now)
            print(f"iteration {it} ({time.perf_counter() - start:.0f} s): return {now:.1f} (best {best:.1f})", flush=True)
    print(f"after {time.perf_counter() - start:.0f} s, {it} iterations: best {best:.1f}; zero policy {zero:.1f}; supervisor {sup:.1f}")


if __name__ == "__main__":
    main()
