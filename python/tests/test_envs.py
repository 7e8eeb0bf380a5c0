"""The Gymnasium environments: the checker, seeding, the vector env against single envs,
randomisation, rendering."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cubli
from cubli.envs import CubliEnv, CubliVectorEnv

IDS = ["cubli/Balance-v0", "cubli/EdgeBalance-v0", "cubli/JumpUp-v0", "cubli/Fall-v0", "cubli/Walk-v0"]

#: Every (environment, plant) pair the plant can run: the paper model has no floor
#: and balances only the corner.
PLANTED = [
    ("cubli/Balance-v0", "exact"),
    ("cubli/Balance-v0", "paper"),
    ("cubli/Balance-v0", "rapier"),
    ("cubli/Balance-v0", "rapier-rigid"),
    ("cubli/EdgeBalance-v0", "exact"),
    ("cubli/EdgeBalance-v0", "rapier"),
    ("cubli/EdgeBalance-v0", "rapier-rigid"),
    ("cubli/JumpUp-v0", "exact"),
    ("cubli/JumpUp-v0", "rapier"),
    ("cubli/JumpUp-v0", "rapier-rigid"),
]


@pytest.mark.parametrize("env_id,scaled", [(i, True) for i in IDS] + [(i, False) for i in IDS])
def test_the_checker_passes(env_id, scaled):
    env = gym.make(env_id, render_mode="rgb_array", scaled=scaled)
    check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert obs.dtype == env.observation_space.dtype == np.float32
    assert env.action_space.dtype == np.float32
    picture = env.render()
    assert picture.dtype == np.uint8 and picture.shape == (360, 480, 3)
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 10, "the picture shows something"


@pytest.mark.parametrize("env_id,plant", PLANTED)
def test_the_checker_passes_on_every_plant(env_id, plant):
    env = gym.make(env_id, plant=plant)
    assert env.unwrapped.scene.get("plant") == cubli.envs.PLANTS[plant]
    check_env(env.unwrapped, skip_render_check=True)


def test_a_plant_that_cannot_run_the_task_or_does_not_exist_is_refused():
    with pytest.raises(ValueError, match="expected one of rapier, rapier-rigid, exact, paper"):
        gym.make("cubli/Balance-v0", plant="mujoco")
    with pytest.raises(ValueError, match="floor"):
        gym.make("cubli/JumpUp-v0", plant="paper")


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


@pytest.mark.parametrize("env_id,plant", [(IDS[0], None), (IDS[1], None), (IDS[0], "rapier-rigid")])
def test_a_seeded_episode_repeats_bit_for_bit(env_id, plant):
    a = rollout(gym.make(env_id, plant=plant), seed=11, steps=300)
    b = rollout(gym.make(env_id, plant=plant), seed=11, steps=300)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    c = rollout(gym.make(env_id, plant=plant), seed=12, steps=300)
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


def test_bad_randomisation_is_refused_when_the_env_is_made(root):
    with pytest.raises(ValueError, match=r"field `true_params\.mm`"):
        CubliEnv(randomize={"true_params.mm": ("uniform", 1.0, 2.0)})
    with pytest.raises(ValueError, match=r"field `true_params\.m`.*must be positive"):
        CubliEnv(randomize={"true_params.m": ("uniform", -1.0, 2.0)})
    with pytest.raises(ValueError, match="low above high"):
        CubliEnv(randomize={"true_params.m": ("uniform", 2.0, 1.0)})
    with pytest.raises(ValueError, match="needs `sensors`"):
        CubliEnv(observe="raw")
    # Every value a rule can draw is checked, a normal's reach too.
    with pytest.raises(ValueError, match=r"field `true_params\.m`.*must be positive"):
        CubliEnv(randomize={"true_params.m": ("normal", 1.4, 0.4)})
    CubliEnv(randomize={"true_params.m": ("normal", 1.4, 0.05)})
    # Fields the env draws itself are refused, not silently overridden.
    with pytest.raises(ValueError, match=r"randomize\['seed'\]: the env sets this field"):
        CubliEnv(randomize={"seed": 5})
    with pytest.raises(ValueError, match=r"the env sets this field.*init_deg=0"):
        CubliEnv(randomize={"initial.attitude_deg[0]": ("uniform", -1.0, 1.0)})
    CubliEnv(init_deg=0, randomize={"initial.attitude_deg[0]": ("uniform", -1.0, 1.0)})
    # A value the scene takes and the plant cannot (rapier-rigid's mass split) is refused here
    # too, naming the parameters, not at a later reset.
    big_rotor = {"true_params.iw": ("choice", [5e-4, 0.0115])}
    for make in (lambda: gym.make("cubli/JumpUp-v0", randomize=big_rotor), lambda: CubliEnv(plant="rapier-rigid", randomize=big_rotor)):
        with pytest.raises(cubli.SceneError, match=r"randomize can draw true_params\.iw=0\.0115, which the plant cannot take.*cannot split the parameters"):
            make()
    # Combinations count: a heavier cube that only the lighter rotors make buildable passes.
    mass = {"true_params.m": ("uniform", 1.3, 1.5)}
    with pytest.raises(cubli.SceneError, match=r"true_params\.m=1\.5, which the plant cannot take"):
        CubliEnv(scene=root / "scenes" / "sensing-mahony.ron", randomize=mass)
    CubliEnv(scene=root / "scenes" / "sensing-mahony.ron", randomize={**mass, "true_params.iw": ("choice", [5e-4, 7e-4])})
    with pytest.raises(ValueError, match=r"refusing to start.*allow_large=True"):
        CubliVectorEnv(num_envs=10**9)


def test_normal_draws_stay_within_their_checked_reach():
    from cubli.envs import NORMAL_REACH

    env = CubliEnv(randomize={"true_params.m": ("normal", 1.4, 0.05)})
    masses = []
    for s in range(200):
        env.reset(seed=s)
        masses.append(env._cubes.scene(0).get("true_params.m"))
    assert max(abs(m - 1.4) for m in masses) <= NORMAL_REACH * 0.05
    assert np.std(masses) > 0.03


@pytest.mark.parametrize("vector", [False, True])
def test_the_reward_is_finite_and_follows_one_rule_for_every_action(vector):
    """An action acts clipped, a NaN as 0; its penalty is that of what acts (a NaN as full
    scale): so 1e3 scores as 1.0 does, and no action gives a non-finite reward."""

    def step(action):
        if vector:
            env = CubliVectorEnv(num_envs=2)
            env.reset(seed=3)
            # Sub-env 0 is seeded as the single env: the same start, the same rule.
            obs, r, term, _, _ = env.step(np.array([action, action], dtype=np.float32))
            return obs[0], float(r[0]), bool(term[0])
        env = CubliEnv()
        env.reset(seed=3)
        obs, r, term, _, _ = env.step(np.array(action, dtype=np.float32))
        return obs, r, term

    inf, nan = float("inf"), float("nan")
    full = step([1.0, -1.0, 1.0])
    for big in ([1e3, -1e3, 1e3], [inf, -inf, inf]):
        got = step(big)
        assert np.array_equal(got[0], full[0]) and got[1] == full[1], (big, got, full)
    zero = step([0.0, 0.0, 0.0])
    got = step([nan, nan, nan])
    assert np.array_equal(got[0], zero[0]), "a NaN entry acts as 0 V"
    assert got[1] == pytest.approx(zero[1] - 1e-3), "and costs what full scale costs"
    assert not got[2]
    for action in ([nan, 1.0, -inf], [1e30, nan, 0.0]):
        _, r, term = step(action)
        assert np.isfinite(r) and -0.001 <= r <= 1.0 and not term


def test_actions_of_the_wrong_shape_say_what_an_action_is():
    env = CubliEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"an action: expected shape \(3,\).*got shape \(2,\)"):
        env.step(np.zeros(2, dtype=np.float32))
    with pytest.raises(ValueError, match=r"an action: expected floats of shape \(3,\)"):
        env.step(["a", "b", "c"])
    venv = CubliVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions for 2 cubes: expected shape \(2, 3\)"):
        venv.step(np.zeros(3, dtype=np.float32))


def test_an_env_can_be_used_and_dropped_on_another_thread(tmp_path):
    import gc
    import threading

    env = CubliEnv(render_mode="rerun", record_dir=tmp_path)
    env.reset(seed=0)
    errors = []

    def use():
        try:
            for _ in range(20):
                env.step(env.action_space.sample())
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    t = threading.Thread(target=use)
    t.start()
    t.join()
    assert not errors, errors
    holder = [env]
    del env

    def drop():
        holder.clear()
        gc.collect()

    t = threading.Thread(target=drop)
    t.start()
    t.join()
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names and not [n for n in names if "partial" in n], names



def test_raw_observations_are_the_imu_and_encoders(root):
    env = CubliEnv(scene=root / "scenes" / "sensing-mahony.ron", observe="raw", scaled=False)
    obs, _ = env.reset(seed=0)
    # Standing nearly upright at rest, the accelerometer reads about g.
    names = cubli.OBSERVATION_FIELDS["raw"]
    accel = [names.index(f"accel_{a}") for a in "xyz"]
    assert accel == [3, 4, 5] and len(names) == obs.shape[0]
    assert 9.0 < np.linalg.norm(obs[accel]) < 10.6, obs


def test_measured_observations_are_named_after_the_state():
    env = CubliEnv(task="balance", init_deg=0.0, scaled=False)
    obs, _ = env.reset(seed=0)
    names = cubli.OBSERVATION_FIELDS["measured"]
    assert len(names) == obs.shape[0] and set(names) <= set(cubli.STATE_FIELDS)
    start = np.radians(env.scene.get("initial.attitude_deg"))
    got = [obs[names.index(a)] for a in ("alpha", "beta", "gamma")]
    assert np.allclose(got, start, atol=1e-6), (got, start)


@pytest.mark.parametrize("env_id,plant", [(i, None) for i in IDS] + [(IDS[0], "rapier-rigid"), (IDS[2], "rapier")])
def test_the_vector_env_equals_single_envs_step_for_step(env_id, plant):
    n, steps = 3, 120
    vec = gym.make_vec(env_id, num_envs=n, max_episode_steps=50, plant=plant)
    assert isinstance(vec, CubliVectorEnv)
    singles = [gym.make(env_id, max_episode_steps=50, plant=plant) for _ in range(n)]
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


@pytest.mark.parametrize("env_id", IDS[:2])
def test_the_equilibrium_is_the_observation_at_the_balance(env_id):
    """Started at rest on the task's balance, the observation is ``equilibrium`` and the relative
    one zero (to float32). The jump-up ends on the corner: its equilibrium is Balance-v0's."""
    env = gym.make(env_id)
    scene = env.unwrapped.scene
    pose = scene.get("initial.pose")
    if isinstance(pose, dict) and "Edge" in pose:
        at_balance = scene.with_values([("initial.pose[1]", 0.0)])
    else:
        at_balance = scene.with_values([("initial.pose", "Corner"), ("initial.attitude_deg", [0.0, 0.0, 0.0])])
    for relative in (False, True):
        for scaled in (False, True):
            e = gym.make(env_id, scene=at_balance, init_deg=0.0, relative=relative, scaled=scaled)
            obs, _ = e.reset(seed=0)
            expected = np.zeros(9, np.float32) if relative else e.unwrapped.equilibrium
            assert np.allclose(obs, expected, atol=1e-6), (relative, scaled, obs, expected)
    unscaled = gym.make(env_id, scaled=False).unwrapped.equilibrium
    if env_id == "cubli/EdgeBalance-v0":
        assert abs(unscaled[1] - 0.6155) < 1e-3, "the edge balance's pitch"
    else:
        assert np.array_equal(gym.make("cubli/JumpUp-v0", scaled=False).unwrapped.equilibrium, unscaled)
    assert np.allclose(env.unwrapped.equilibrium * env.unwrapped.observation_scale, unscaled, atol=1e-7)


def test_the_equilibrium_cannot_be_written_into():
    """Writing into ``equilibrium`` would shift every later relative observation: refused."""
    for env in (gym.make("cubli/Balance-v0", relative=True), gym.make_vec("cubli/Balance-v0", num_envs=2, relative=True)):
        first, _ = env.reset(seed=4)
        with pytest.raises(ValueError, match="read-only"):
            env.unwrapped.equilibrium[0] += 1.0
        again, _ = env.reset(seed=4)
        assert np.array_equal(first, again)


def test_info_carries_the_rewards_terms():
    env = gym.make("cubli/Balance-v0")
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-1.5, 1.5, 3).astype(np.float32)
        _, r, term, _, info = env.step(a)
        assert r == info["reward_balance"] + info["reward_effort"]
        assert info["reward_effort"] == pytest.approx(-0.001 * np.mean(np.clip(a, -1, 1).astype(np.float64) ** 2))
        if term:
            break
    vec = gym.make_vec("cubli/Balance-v0", num_envs=3)
    vec.reset(seed=3)
    _, r, _, _, infos = vec.step(np.zeros((3, 3), np.float32))
    assert np.array_equal(r, infos["reward_balance"] + infos["reward_effort"])


@pytest.mark.parametrize("env_id", IDS)
def test_a_reset_of_the_start_alone_equals_one_through_the_scenes_fields(env_id):
    """A reset that draws only the start and the seed takes a short way (no trip through the
    scene's fields); one that also sets a field, here to the value it has, takes the long way.
    The episodes are the same, bit for bit."""
    v_max = gym.make(env_id).unwrapped.scene.get("params.v_max")
    short = rollout(gym.make(env_id), seed=4, steps=200)
    long = rollout(gym.make(env_id, randomize={"params.v_max": v_max}), seed=4, steps=200)
    assert len(short) == len(long) and all(np.array_equal(x, y) for x, y in zip(short, long))


def test_the_fall_baseline_lowers_the_cube_onto_the_edge():
    """Fall-v0's baseline (the controlled fall) brings the cube from its corner to the edge
    balance and holds it: the reward's balance term near 1 at the end, no termination."""
    env = gym.make("cubli/Fall-v0")
    env.reset(seed=1)
    info = {}
    for _ in range(900):
        _, reward, terminated, truncated, info = env.step(env.unwrapped.baseline_action())
        assert not terminated
    assert info["balance_error_deg"] < 0.5, info
    assert info["reward_balance"] > 0.99


def test_the_walk_baseline_reaches_the_target():
    """Walk-v0's baseline (the walk of four steps along +x) brings the centre to the target
    four sides away: the reward's term from 0 at the start to near 1 at the end."""
    env = gym.make("cubli/Walk-v0")
    env.reset(seed=1)
    first = None
    info = {}
    for _ in range(4000):
        _, reward, terminated, truncated, info = env.step(env.unwrapped.baseline_action())
        assert not terminated
        if first is None:
            first = info["reward_balance"]
        if truncated:
            break
    assert first < 0.01, first
    side = 2 * env.unwrapped.scene.get("params.l") / np.sqrt(3)
    assert info["target_distance_m"] < 0.05 * side, info
    assert info["balance_error_deg"] < 1.0, info
    assert info["reward_balance"] > 0.99, info


def scene_task(name):
    """The task name of a registered id's name."""
    return gym.spec(f"cubli/{name}").kwargs["task"]


def test_every_env_says_its_threshold_its_rate_and_refuses_a_window(root):
    """``spec.reward_threshold`` is set and the baseline clears it; ``render_fps`` is the
    control rate for the single and the vector env alike; ``render_mode="human"`` is refused
    with what to use; ``cubli.__version__`` is pyproject.toml's."""
    import tomllib

    for name in ["Balance-v0", "EdgeBalance-v0", "JumpUp-v0", "Fall-v0", "Walk-v0"]:
        env = gym.make(f"cubli/{name}")
        threshold = env.spec.reward_threshold
        assert threshold is not None, name
        env.reset(seed=3)
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, _ = env.step(env.unwrapped.baseline_action())
            total, done = total + r, term or trunc
        assert total > threshold, (name, total, threshold)
        scene = env.unwrapped.scene
        fps = round(1.0 / (scene.dt * scene.control_every))
        vec = gym.make_vec(f"cubli/{name}", num_envs=2, vectorization_mode="vector_entry_point")
        assert env.metadata["render_fps"] == vec.metadata["render_fps"] == fps, name
        env.close()
        vec.close()
        # gym.make draws a window from the frames (Gymnasium's HumanRendering, over rgb_array);
        # the env alone opens none and says what to use.
        human = gym.make(f"cubli/{name}", render_mode="human")
        assert type(human).__name__ == "HumanRendering" and human.unwrapped.render_mode == "rgb_array"
        with pytest.raises(ValueError, match="render_mode='rerun'"):
            CubliEnv(task=scene_task(name), render_mode="human")
        with pytest.raises(ValueError, match="render_mode='rerun'"):
            CubliVectorEnv(task=scene_task(name), render_mode="human")
    assert cubli.envs.CubliEnv.metadata["render_fps"] == cubli.envs.CubliVectorEnv.metadata["render_fps"] == 250
    with open(root / "python" / "pyproject.toml", "rb") as f:
        assert cubli.__version__ == tomllib.load(f)["project"]["version"]


def test_a_brake_channel_engages_above_one_half_only():
    """JumpUp-v0's brake channels: at 0 (a deterministic policy's early mean) and at 0.3 a wheel
    driven at full volts spins up freely; above 0.5 its brake holds it to the cube."""
    speeds = {}
    for brake in (0.0, 0.3, 0.6):
        env = gym.make("cubli/JumpUp-v0")
        env.reset(seed=0)
        action = np.array([1.0, 0.0, 0.0, brake, -1.0, -1.0], dtype=np.float32)
        for _ in range(50):
            _, _, _, _, info = env.step(action)
        speeds[brake] = abs(info["wheel_speed"][0])
        env.close()
    assert speeds[0.0] > 50.0 and speeds[0.3] == speeds[0.0]
    assert speeds[0.6] < 0.05 * speeds[0.0], speeds


#: Each task's angle scale theta_s as docs/python.md gives it, deg.
ANGLE_SCALE_DEG = {"Balance-v0": 10.0, "EdgeBalance-v0": 10.0, "JumpUp-v0": 54.7356, "Fall-v0": 40.0, "Walk-v0": 90.0}


@pytest.mark.parametrize("env_id", IDS)
def test_the_scaled_observation_is_the_unscaled_over_the_documented_scales(env_id):
    """The scales follow the documented fall through theta_s from the scene's parameters, and
    the scaled observation is the unscaled one divided by them, step for step (the vector env's
    too, through its autoresets)."""
    name = env_id.split("/")[1]
    scaled, unscaled = gym.make(env_id, relative=True), gym.make(env_id, relative=True, scaled=False)
    scene = scaled.unwrapped.scene
    m, g, l, ix, iw = (scene.get(f"params.{k}") for k in ("m", "g", "l", "ix", "iw"))
    theta = np.radians(ANGLE_SCALE_DEG[name])
    omega = np.sqrt(2.0 * m * g * l * (1.0 - np.cos(theta)) / ix)
    expected = [theta] * 3 + [omega] * 3 + [ix * omega / iw] * 3
    assert np.allclose(scaled.unwrapped.observation_scale, expected, rtol=1e-5), name
    assert np.array_equal(unscaled.unwrapped.observation_scale, np.ones(9, np.float32))
    scale = scaled.unwrapped.observation_scale
    rng = np.random.default_rng(0)
    a, _ = scaled.reset(seed=3)
    b, _ = unscaled.reset(seed=3)
    for _ in range(150):
        assert np.allclose(a, b / scale, rtol=1e-6, atol=1e-7)
        action = rng.uniform(-1, 1, size=scaled.action_space.shape).astype(np.float32)
        a, ra, ta, _, _ = scaled.step(action)
        b, rb, tb, _, _ = unscaled.step(action)
        assert ra == rb and ta == tb
        if ta:
            break
    vs = gym.make_vec(env_id, num_envs=3, max_episode_steps=40, relative=True)
    vu = gym.make_vec(env_id, num_envs=3, max_episode_steps=40, relative=True, scaled=False)
    a, _ = vs.reset(seed=1)
    b, _ = vu.reset(seed=1)
    for _ in range(90):
        assert np.allclose(a, b / scale, rtol=1e-6, atol=1e-7)
        actions = rng.uniform(-1, 1, size=vs.action_space.shape).astype(np.float32)
        a, *_ = vs.step(actions)
        b, *_ = vu.step(actions)


def test_scaled_observations_are_of_order_one_where_unscaled_ones_are_not():
    """Balance-v0 under random actions and under its baseline: every scaled component's 95th
    percentile of |x| lies within 0.1 to 5 under random actions (their largest under 10 times
    their smallest) and below 5 under the baseline, where the unscaled ones spread over a
    factor of 30."""
    for scaled in (True, False):
        env = gym.make("cubli/Balance-v0", scaled=scaled)
        rng = np.random.default_rng(0)
        for policy in ("random", "baseline"):
            rows = []
            for seed in range(4):
                obs, _ = env.reset(seed=seed)
                rows.append(obs)
                for _ in range(300):
                    if policy == "random":
                        action = rng.uniform(-1, 1, size=3).astype(np.float32)
                    else:
                        action = env.unwrapped.baseline_action()
                    obs, _, terminated, _, _ = env.step(action)
                    rows.append(obs)
                    if terminated:
                        break
            p95 = np.percentile(np.abs(np.array(rows)), 95, axis=0)
            if scaled:
                assert p95.max() < 5.0, (policy, p95)
                if policy == "random":
                    assert p95.min() > 0.1 and p95.max() < 10 * p95.min(), p95
            elif policy == "random":
                assert p95.max() > 30 * p95.min(), p95


def test_a_curriculum_starts_on_the_baseline_s_own_jump():
    """With ``curriculum=1`` every reset starts in the true state of a step of the supervisor's
    jump: the face, the edge and the way to the corner all appear; each start is a step of the
    path, and the baseline's own actions from there retrace it (restarting loses only the
    contact's warm start)."""
    env = gym.make("cubli/JumpUp-v0", curriculum=1.0, scaled=False)
    path = env.unwrapped._draws.path
    starts = [env.reset(seed=s)[1] for s in range(60)]
    edge = [i["edge_error_deg"] for i in starts]
    assert min(edge) < 5.0 and max(edge) > 44.0, edge
    assert min(i["tilt_deg"] for i in starts) < 20.0, "some start on the way to the corner"

    # The baseline from the face, its observations and actions at each step.
    follow = gym.make("cubli/JumpUp-v0", scaled=False)
    obs, _ = follow.reset(seed=0)
    seen, actions = [obs], []
    for _ in range(len(path) - 1):
        actions.append(follow.unwrapped.baseline_action())
        obs, *_ = follow.step(actions[-1])
        seen.append(obs)
    for k in (len(path) // 3, len(path) // 2, 2 * len(path) // 3):
        env.unwrapped._draws.path = [path[k]]
        obs, _ = env.reset(seed=1)
        assert np.allclose(obs, seen[k], atol=1e-5), (k, obs, seen[k])
        for j in range(k, min(k + 25, len(actions))):
            obs, *_ = env.step(actions[j])
        assert np.allclose(obs[:3], seen[j + 1][:3], atol=np.radians(0.5)), (k, obs, seen[j + 1])


def test_the_shaping_terms_pay_for_the_edge_and_the_corner():
    """``reward_edge`` is 0 lying on the face, near 1 on the edge (its error there the edge
    angle); ``reward_corner`` is Balance-v0's balance term; the reward adds them with the
    ``shaping`` weights; a curriculum off the jump-up and bad values are refused."""
    face = gym.make("cubli/JumpUp-v0", shaping={"edge": 0.5, "corner": 3.0})
    face.reset(seed=0)
    _, r, _, _, info = face.step(np.zeros(6, np.float32))
    assert abs(info["edge_error_deg"] - 45.0) < 0.5 and info["reward_edge"] < 0.03, info
    assert info["reward_corner"] == 0.0, "54.7 deg off the corner"
    assert r == info["reward_balance"] + info["reward_effort"] + 0.5 * info["reward_edge"]
    edge = gym.make("cubli/EdgeBalance-v0", init_deg=0.0, shaping={"edge": 2.0})
    edge.reset(seed=0)
    _, r, _, _, info = edge.step(edge.unwrapped.baseline_action())
    # On the hinge the cube turns about the edge alone: off the edge balance by the edge angle.
    assert info["edge_error_deg"] == pytest.approx(info["balance_error_deg"], abs=1e-9), info
    assert 2.0 < info["edge_error_deg"] < 3.5 and info["reward_edge"] > 0.99, info
    assert r == pytest.approx(info["reward_balance"] + info["reward_effort"] + 2.0 * info["reward_edge"], abs=1e-12)
    assert 1 - min(info["edge_error_deg"] / 45.0, 1.0) ** 2 == pytest.approx(info["reward_edge"], abs=1e-12)
    corner = gym.make("cubli/Balance-v0", shaping={"corner": 1.5})
    corner.reset(seed=2)
    _, r, _, _, info = corner.step(np.zeros(3, np.float32))
    assert info["reward_corner"] == pytest.approx(info["reward_balance"], abs=1e-12), "the same term, e_ref 10 deg"
    assert r == pytest.approx(info["reward_balance"] + info["reward_effort"] + 1.5 * info["reward_corner"], abs=1e-12)
    vec = gym.make_vec("cubli/JumpUp-v0", num_envs=2, shaping={"edge": 0.5})
    vec.reset(seed=0)
    _, rs, _, _, infos = vec.step(np.zeros((2, 6), np.float32))
    assert np.array_equal(rs, infos["reward_balance"] + infos["reward_effort"] + 0.5 * infos["reward_edge"])
    with pytest.raises(ValueError, match="only the jump-up"):
        gym.make("cubli/Balance-v0", curriculum=0.5)
    with pytest.raises(ValueError, match="share of the resets"):
        gym.make("cubli/JumpUp-v0", curriculum=1.5)
    with pytest.raises(ValueError, match="at or above 0"):
        gym.make("cubli/JumpUp-v0", shaping={"edge": -1.0})
    with pytest.raises(ValueError, match="expected one of 'edge', 'corner'"):
        gym.make("cubli/JumpUp-v0", shaping={"face": 1.0})


def test_the_contact_envs_are_the_same_on_one_thread_and_on_two():
    """JumpUp-v0 on the exact plant's contacts, 64 cubes under random actions with resets: the
    observations and rewards bit for bit the same stepped on one thread and on two (each run in
    a process of its own: the thread pool is sized once a process)."""
    import hashlib
    import os
    import subprocess
    import sys

    script = (
        "import hashlib, numpy as np, gymnasium as gym, cubli\n"
        "env = gym.make_vec('cubli/JumpUp-v0', num_envs=64)\n"
        "obs, _ = env.reset(seed=3)\n"
        "rng = np.random.default_rng(0)\n"
        "h = hashlib.sha256(obs.tobytes())\n"
        "for _ in range(300):\n"
        "    obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))\n"
        "    h.update(obs.tobytes()); h.update(r.tobytes()); h.update(term.tobytes())\n"
        "print(h.hexdigest())\n"
    )
    digests = []
    for threads in ("1", "2"):
        out = subprocess.run(
            [sys.executable, "-c", script],
            env={**os.environ, "RAYON_NUM_THREADS": threads},
            capture_output=True,
            text=True,
            check=True,
        )
        digests.append(out.stdout.strip())
    assert len(digests[0]) == len(hashlib.sha256().hexdigest())
    assert digests[0] == digests[1]
