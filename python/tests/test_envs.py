"""The Gymnasium environments: the checker, seeding, the vector env against single envs,
randomisation, rendering."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cubli
from cubli.envs import CubliEnv, CubliVectorEnv

IDS = ["cubli/Balance-v0", "cubli/EdgeBalance-v0", "cubli/JumpUp-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_the_checker_passes(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert obs.dtype == env.observation_space.dtype == np.float32
    assert env.action_space.dtype == np.float32
    picture = env.render()
    assert picture.dtype == np.uint8 and picture.shape == (360, 480, 3)
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 10, "the picture shows something"


def rollout(env, seed, steps, rng_seed=5):
    rng = np.random.default_rng(rng_seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(np.append(obs, [r, term, trunc]))
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return out


@pytest.mark.parametrize("env_id", IDS[:2])
def test_a_seeded_episode_repeats_bit_for_bit(env_id):
    a = rollout(gym.make(env_id), seed=11, steps=300)
    b = rollout(gym.make(env_id), seed=11, steps=300)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    c = rollout(gym.make(env_id), seed=12, steps=300)
    assert not np.array_equal(a[0], c[0]), "another seed draws another start"


def test_randomised_fields_and_sensor_noise_come_from_the_seed(root):
    randomize = {"true_params.m": ("uniform", 1.3, 1.5), "true_params.iw": ("choice", [5e-4, 7e-4])}
    scene = cubli.load_scene(root / "scenes" / "sensing-mahony.ron")
    env = CubliEnv(scene=scene, randomize=randomize)
    env.reset(seed=3)
    m1 = env._cubes.scene(0).get("true_params.m")
    obs1 = [env.step(np.zeros(3, np.float32))[0] for _ in range(50)]
    env.reset(seed=3)
    assert env._cubes.scene(0).get("true_params.m") == m1
    assert all(np.array_equal(x, y) for x, y in zip(obs1, [env.step(np.zeros(3, np.float32))[0] for _ in range(50)]))
    masses = set()
    for s in range(10):
        env.reset(seed=100 + s)
        masses.add(env._cubes.scene(0).get("true_params.m"))
    assert len(masses) == 10 and all(1.3 <= m <= 1.5 for m in masses)


def test_bad_randomisation_is_refused_when_the_env_is_made():
    with pytest.raises(ValueError, match=r"field `true_params\.mm`"):
        CubliEnv(randomize={"true_params.mm": ("uniform", 1.0, 2.0)})
    with pytest.raises(ValueError, match=r"field `true_params\.m`.*must be positive"):
        CubliEnv(randomize={"true_params.m": ("uniform", -1.0, 2.0)})
    with pytest.raises(ValueError, match="low above high"):
        CubliEnv(randomize={"true_params.m": ("uniform", 2.0, 1.0)})
    with pytest.raises(ValueError, match="needs `sensors`"):
        CubliEnv(observe="raw")


def test_raw_observations_are_the_imu_and_encoders(root):
    env = CubliEnv(scene=root / "scenes" / "sensing-mahony.ron", observe="raw")
    obs, _ = env.reset(seed=0)
    # Standing nearly upright at rest, the accelerometer reads about g.
    assert 9.0 < np.linalg.norm(obs[3:6]) < 10.6, obs


@pytest.mark.parametrize("env_id", IDS)
def test_the_vector_env_equals_single_envs_step_for_step(env_id):
    n, steps = 3, 120
    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=50)
    assert isinstance(vec, CubliVectorEnv)
    singles = [gym.make(env_id, max_episode_steps=50) for _ in range(n)]
    rng = np.random.default_rng(0)
    obs, _ = vec.reset(seed=21)
    single_obs = [e.reset(seed=21 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(obs, np.stack(single_obs))
    pending = [False] * n
    resets = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32)
        obs, rew, term, trunc, infos = vec.step(actions)
        for i, e in enumerate(singles):
            if pending[i]:  # NEXT_STEP autoreset: this step resets sub-env i
                o, info = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = e.step(actions[i])
            assert infos["tilt_deg"][i] == info["tilt_deg"]
            assert np.array_equal(infos["current"][i], info["current"])
            resets += pending[i]
            pending[i] = te or tr
            assert np.array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
    assert resets >= n, "episodes ended and were reset within the comparison"


def test_the_vector_env_renders_and_gives_baseline_actions():
    vec = CubliVectorEnv(num_envs=4, render_mode="rgb_array")
    vec.reset(seed=0)
    pictures = vec.render()
    assert len(pictures) == 4 and pictures[0].shape == (180, 240, 3)
    total = np.zeros(4)
    for _ in range(500):
        _, r, term, trunc, _ = vec.step(vec.baseline_actions())
        total += r
        assert not term.any()
    assert (total > 490).all(), total


def test_rerun_rendering_writes_each_episode(tmp_path):
    env = CubliEnv(render_mode="rerun", record_dir=tmp_path)
    env.reset(seed=0)
    for _ in range(20):
        env.step(env.baseline_action())
    env.reset(seed=1)
    env.close()
    files = sorted(p.name for p in tmp_path.glob("*.rrd"))
    assert len(files) == 2, files
    assert all((tmp_path / f).stat().st_size > 1000 for f in files)


@pytest.mark.parametrize("task,steps", [("jump-up", 1500), ("edge-balance", 1000)])
def test_the_baseline_through_the_env_does_the_task(task, steps):
    """The jump-up's supervisor, its volts and brakes passed through the action, jumps from the
    face to the corner in 6 s; the edge LQR holds the edge."""
    env = CubliEnv(task=task)
    env.reset(seed=0)
    for _ in range(steps):
        _, _, terminated, _, info = env.step(env.baseline_action())
        assert not terminated
    assert info["balance_error_deg"] < 2.0, info
    if task == "jump-up":
        assert info["tilt_deg"] < 2.0, "on the corner, not only on the edge"


def test_episode_recordings_never_replace_earlier_files(tmp_path):
    for _ in range(2):
        env = CubliEnv(render_mode="rerun", record_dir=tmp_path)
        env.reset(seed=0)
        env.step(env.baseline_action())
        env.close()
    assert len(list(tmp_path.glob("*.rrd"))) == 2
