"""A learned controller on the native vector env: augmented random search (Mania et al. 2018,
V1 with the top directions) over a linear policy on the env's scaled observation, without a bias,
balances the cube on its corner from 5 deg and on its edge from 3 deg (the observation taken
relative to the balance, ``relative=True``) for 1000 steps on the exact plant; its return is
printed beside the LQR's through the same env."""

import time

import gymnasium as gym
import numpy as np
import pytest

import cubli  # noqa: F401  (registers the environments)

def episode_returns(env, policies, seed):
    """Returns of one episode per policy (policy k drives sub-env k), from reset(seed)."""
    obs, _ = env.reset(seed=seed)
    n = env.num_envs
    total = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    for _ in range(env.max_episode_steps):
        act = np.clip(np.einsum("kij,kj->ki", policies, obs), -1.0, 1.0).astype(np.float32)
        obs, r, term, trunc, _ = env.step(act)
        total += np.where(alive, r, 0.0)
        alive &= ~(term | trunc)
        if not alive.any():
            break
    return total


def baseline_returns(env, seed):
    obs, _ = env.reset(seed=seed)
    total = np.zeros(env.num_envs)
    alive = np.ones(env.num_envs, dtype=bool)
    for _ in range(env.max_episode_steps):
        obs, r, term, trunc, _ = env.step(env.baseline_actions())
        total += np.where(alive, r, 0.0)
        alive &= ~(term | trunc)
    return total


@pytest.mark.parametrize("env_id,kwargs", [("cubli/Balance-v0", {}), ("cubli/EdgeBalance-v0", {"relative": True})])
def test_random_search_learns_to_balance(env_id, kwargs):
    start = time.perf_counter()
    directions, top, step, noise = 16, 8, 0.05, 0.1
    env = gym.make_vec(env_id, num_envs=2 * directions, **kwargs)
    rng = np.random.default_rng(0)
    w = np.zeros((3, 9))
    best = -np.inf
    for it in range(300):
        delta = rng.standard_normal((directions, 3, 9))
        policies = np.concatenate([w + noise * delta, w - noise * delta])
        r = episode_returns(env, policies, seed=1000 + it)
        plus, minus = r[:directions], r[directions:]
        order = np.argsort(-np.maximum(plus, minus))[:top]
        sd = np.concatenate([plus[order], minus[order]]).std() + 1e-8
        w = w + step / (top * sd) * np.einsum("k,kij->ij", plus[order] - minus[order], delta[order])
        if it % 10 == 9:
            best = max(best, episode_returns(env, np.repeat(w[None], env.num_envs, 0), seed=7).mean())
            print(f"{env_id}: iteration {it + 1}: mean return {best:.1f}")
            if best > 990:
                break
    eval_env = gym.make_vec(env_id, num_envs=32, **kwargs)
    learned = episode_returns(eval_env, np.repeat(w[None], 32, 0), seed=12345)
    lqr = baseline_returns(eval_env, seed=12345)
    print(f"{env_id}: learned linear policy: return {learned.mean():.2f} (min {learned.min():.2f}); "
          f"LQR through the same env: {lqr.mean():.2f} (min {lqr.min():.2f}); "
          f"{time.perf_counter() - start:.0f} s")
    # Balanced: no episode of the 32 from fresh starts falls before 1000 steps.
    obs, _ = eval_env.reset(seed=999)
    fell = np.zeros(32, dtype=bool)
    for _ in range(1000):
        act = np.clip((w @ (obs).T).T, -1, 1).astype(np.float32)
        obs, _, term, trunc, _ = eval_env.step(act)
        fell |= term
    assert not fell.any(), f"{fell.sum()} of 32 fell"
    assert learned.min() > 900, learned
