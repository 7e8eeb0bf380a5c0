"""The Stable-Baselines3 adapter over the native vector env (needs ``pip install "./python[sb3]"``;
skipped without it)."""

import gymnasium as gym
import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.env_checker import check_env  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import cubli  # noqa: E402,F401
from cubli.sb3 import VecEnv  # noqa: E402


def test_its_transitions_are_the_single_envs_with_a_same_step_reset():
    """Four cubes under random actions through 400 steps, against four single envs seeded the
    same and reset when they end: the same observations, rewards and ends, the terminal
    observation and the time limit in the infos, and no transition across an episode's end."""
    n, seed = 4, 11
    env = VecEnv("cubli/Balance-v0", n_envs=n, seed=seed)
    singles = [gym.make("cubli/Balance-v0") for _ in range(n)]
    obs = env.reset()
    for i, s in enumerate(singles):
        first, _ = s.reset(seed=seed + i)
        assert np.array_equal(obs[i], first)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(400):
        actions = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
        obs, rewards, dones, infos = env.step(actions)
        for i, s in enumerate(singles):
            o, r, term, trunc, _ = s.step(actions[i])
            assert rewards[i] == np.float32(r) and dones[i] == (term or trunc)
            if term or trunc:
                ends += 1
                assert np.array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (trunc and not term)
                # The next episode's start, in the same step, from the sub-env's generator.
                o, _ = s.reset()
                assert np.array_equal(obs[i], o), i
            else:
                assert np.array_equal(obs[i], o), i
                assert "terminal_observation" not in infos[i]
    assert ends >= 8, ends
    env.close()


def test_ppo_learns_on_it_and_it_passes_sb3_s_checks(tmp_path, monkeypatch):
    """SB3's checker on a single env, and a short PPO run on the adapter (a smoke test; the
    learning figures are in python/benches/ppo.py and sb3.py)."""
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # SB3's logger makes a folder of its own
    check_env(gym.make("cubli/Balance-v0"))
    env = VecEnv("cubli/Balance-v0", n_envs=4, seed=0)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(512)
    actions, _ = model.predict(env.reset(), deterministic=True)
    assert actions.shape == (4, 3)
    assert len(env.env_method("baseline_action")) == 4
    assert env.get_attr("render_mode") == [None] * 4
    # The same interface as SB3's own vector env over single envs.
    dummy = DummyVecEnv([lambda: gym.make("cubli/Balance-v0")] * 2)
    assert dummy.observation_space == env.observation_space and dummy.action_space == env.action_space
