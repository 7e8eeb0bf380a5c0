"""Steps per second of the environments on each plant: the single env from a Python loop and
the native vector env at 1, 64, 256 and 4096 cubes, for Balance-v0 (exact, rapier,
rapier-rigid; and on the floor, exact and rapier-rigid) and JumpUp-v0 (exact, rapier-rigid,
rapier), beside MuJoCo from the same loop when it is installed (pip install
"gymnasium[mujoco]"): Gymnasium's InvertedPendulum-v5, and the same cube on a plane (a free box
with three rotors on hinges, torque motors, 4 Euler steps of 1 ms a step, reset as often as
JumpUp-v0's episodes end under random actions in the same run). Two workloads: random actions with resets (the usual benchmark; an
episode under random volts lasts some 100 steps, so resets weigh), and a still cube (init_deg=0,
zero volts: stepping only). The vector env is measured on one core and on all of them
(RAYON_NUM_THREADS, read once per process: each such figure comes from a child process). Then
the cost of a Python controller in cubli.run. Prints markdown tables.

    python python/benches/speed.py
"""

import functools
import json
import os
import subprocess
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np

import cubli  # noqa: F401  (registers the environments)


def single(env, seconds=2.0, random=True, episodes=None):
    """Steps/s of `env` from a Python loop; with `episodes` a list, the mean episode length is
    appended to it."""
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    acts = rng.uniform(-1, 1, (4096,) + env.action_space.shape).astype(np.float32)
    n, resets, start = 0, 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for k in range(250):
            _, _, term, trunc, _ = env.step(acts[k] if random else zero)
            if term or trunc:
                env.reset()
                resets += 1
        n += 250
    if episodes is not None:
        episodes.append(n / max(resets, 1))
    return n / (time.perf_counter() - start)


def cube_xml():
    """The jump-up's cube as MJCF: a box of side 2 l / sqrt 3 in its own frame (faces normal to
    the wheel axes), its mass and locked inertia about the centre of mass less the rotors',
    and three rotors (discs: axial inertia Iw, Iw / 2 across, 10 g each, at the centre) on
    hinges along the box's axes."""
    scene = cubli.default_scene("jump-up")
    m, l, iw = (scene.get(f"params.{k}") for k in ("m", "l", "iw"))
    j_o = np.diag([scene.get(f"params.{k}") for k in ("ix", "iy", "iz")])
    r = np.array([0.0, 0.0, l])
    j_c = j_o - m * (r @ r * np.eye(3) - np.outer(r, r))
    s6, s3, s2 = np.sqrt(6), np.sqrt(3), np.sqrt(2)
    a = np.array([[np.sqrt(2 / 3), -1 / s6, -1 / s6], [0.0, 1 / s2, -1 / s2], [1 / s3, 1 / s3, 1 / s3]])
    body = a.T @ j_c @ a - 2 * iw * np.eye(3)
    full = " ".join(f"{x:.9g}" for x in (body[0, 0], body[1, 1], body[2, 2], body[0, 1], body[0, 2], body[1, 2]))
    h = l / s3
    rotors = "".join(
        f'<body><joint name="{n}" type="hinge" axis="{ax}"/>'
        f'<inertial pos="0 0 0" mass="0.01" diaginertia="{d}"/></body>'
        for n, ax, d in (
            ("A", "1 0 0", f"{iw} {iw / 2} {iw / 2}"),
            ("B", "0 1 0", f"{iw / 2} {iw} {iw / 2}"),
            ("C", "0 0 1", f"{iw / 2} {iw / 2} {iw}"),
        )
    )
    motors = "".join(f'<motor joint="{n}" gear="0.5" ctrlrange="-1 1"/>' for n in "ABC")
    return (
        '<mujoco><option timestep="0.001" integrator="Euler"/><worldbody>'
        '<geom type="plane" size="2 2 0.1" friction="0.8"/>'
        f'<body pos="0 0 {h}"><freejoint/><inertial pos="0 0 0" mass="{m - 0.03}" fullinertia="{full}"/>'
        f'<geom type="box" size="{h} {h} {h}" density="0" friction="0.8"/>{rotors}</body>'
        f"</worldbody><actuator>{motors}</actuator></mujoco>"
    )


def mujoco_cube(episode, seconds=2.0):
    """Steps/s of the cube in MuJoCo from a Python loop as `single` runs an env: random actions,
    4 physics steps a step, the observation (qpos, qvel) read each step, a reset (to the start,
    a random tilt) every `episode` steps."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(cube_xml())
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (4096, 3))
    every = max(int(round(episode)), 1)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for k in range(250):
            data.ctrl[:] = acts[k]
            mujoco.mj_step(model, data, nstep=4)
            obs = np.concatenate((data.qpos, data.qvel))
            if (n + k) % every == every - 1:
                mujoco.mj_resetData(model, data)
                data.qpos[3:7] += 0.01 * rng.standard_normal(4)
                mujoco.mj_forward(model, data)
        n += 250
    del obs
    return n / (time.perf_counter() - start)


def vector(env_id, num_envs, seconds=2.0, random=True, **kwargs):
    env = gym.make_vec(env_id, num_envs=num_envs, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (8,) + env.action_space.shape).astype(np.float32)
    if not random:
        acts[:] = 0.0
    n, start = 0, time.perf_counter()
    while n < 3 or time.perf_counter() - start < seconds:
        env.step(acts[n % 8])
        n += 1
    return n * num_envs / (time.perf_counter() - start)


@functools.cache
def floor_balance():
    """Balance-v0's scene standing on the floor instead of the pivot (written once)."""
    here = os.path.dirname(os.path.abspath(__file__))
    text = open(os.path.join(here, "..", "..", "scenes", "gym", "balance.ron")).read()
    text = text.replace("    plant: Exact,", "    plant: Exact,\n    support: Floor(friction: 0.8, restitution: 0.0),", 1)
    path = os.path.join(tempfile.mkdtemp(), "balance-on-the-floor.ron")
    with open(path, "w") as f:
        f.write(text)
    return cubli.load_scene(path)


#: (env id, plant, scene or None, label): the rows of the tables.
ROWS = [
    ("cubli/Balance-v0", "exact", None, "Balance-v0, exact"),
    ("cubli/Balance-v0", "rapier", None, "Balance-v0, rapier"),
    ("cubli/Balance-v0", "rapier-rigid", None, "Balance-v0, rapier-rigid"),
    ("cubli/Balance-v0", "exact", "floor", "Balance-v0 on the floor, exact"),
    ("cubli/Balance-v0", "rapier-rigid", "floor", "Balance-v0 on the floor, rapier-rigid"),
    ("cubli/JumpUp-v0", "exact", None, "JumpUp-v0, exact (its default)"),
    ("cubli/JumpUp-v0", "rapier-rigid", None, "JumpUp-v0, rapier-rigid"),
    ("cubli/JumpUp-v0", "rapier", None, "JumpUp-v0, rapier"),
]
SIZES = (1, 64, 256, 4096)


def reset_cost(env_id, count=300):
    """Microseconds per reset: the single env's reset() (a new start, no new seed), the same
    seeded (Gymnasium makes a new generator), the extension's part of it, and that part when a
    randomized field (set to the value it has) sends it through the scene's fields."""
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    out = []
    for seeded in (False, True):
        start = time.perf_counter()
        for i in range(count):
            env.reset(seed=i if seeded else None)
        out.append((time.perf_counter() - start) / count * 1e6)
    v_max = env.scene.get("params.v_max")
    for e in (env, gym.make(env_id, randomize={"params.v_max": v_max}).unwrapped):
        e.reset(seed=0)
        fields, seed = e._draws.draw(e.np_random)
        start = time.perf_counter()
        for _ in range(count):
            e._cubes.reset([(0, fields, seed)], e._obs)
        out.append((time.perf_counter() - start) / count * 1e6)
    return out


def controller_cost(repeats=3):
    """Microseconds per step of cubli.run on the exact plant (20 s at 1 kHz, the controller every
    step) under the built-in LQR and under Python callables: the difference is a call's cost."""
    scene = cubli.default_scene("balance")
    scene.set("control_every", 1)
    zeros = [0.0, 0.0, 0.0]
    out = []
    for name, c, output in (
        ("built-in open loop (0 V)", "open-loop", "volts"),
        ("built-in LQR", "lqr", "volts"),
        ("Python callable returning a list", lambda state: zeros, "volts"),
        ("Python callable with NumPy arithmetic", lambda state: -0.0 * state[11:14], "volts"),
        ("Python callable returning a body torque (output=\"torque\")", lambda state: zeros, "torque"),
        ("Python callable allocating with volts_for_torque", lambda state: cubli.volts_for_torque(scene, zeros, state[8:11]), "volts"),
    ):
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            _, trajectory = cubli.run(scene, controller=c, duration=20.0, output=output)
            best = min(best, (time.perf_counter() - start) / len(trajectory["t"]))
        out.append((name, best * 1e6))
    return out


def row_kwargs(row, random):
    """The environment's keyword arguments for ROWS[row]."""
    env_id, plant, scene, _ = ROWS[row]
    kwargs = {"plant": plant}
    if scene == "floor":
        kwargs["scene"] = floor_balance()
    if not random:
        kwargs["init_deg"] = 0.0
    return env_id, kwargs


def vector_on(cores, row, random, sizes):
    """The vector env's steps/s of ROWS[row] at each size, in a child process on `cores` cores."""
    env = dict(os.environ, RAYON_NUM_THREADS=str(cores))
    args = [sys.executable, __file__, "--vector", str(row), str(int(random))] + [str(n) for n in sizes]
    return json.loads(subprocess.run(args, env=env, capture_output=True, text=True, check=True).stdout)


def main():
    if sys.argv[1:2] == ["--vector"]:
        row, random, sizes = int(sys.argv[2]), sys.argv[3] == "1", [int(n) for n in sys.argv[4:]]
        env_id, kwargs = row_kwargs(row, random)
        print(json.dumps([vector(env_id, n, random=random, with_info=False, **kwargs) for n in sizes]))
        return
    cores = os.cpu_count()
    counts = (1, cores) if cores > 1 else (1,)
    episodes = []
    for random, label in ((True, "random actions, resets"), (False, "still cube, stepping only")):
        print(f"\n{label}, env steps/s (a step is 4 physics steps; the vector env on 1 and {cores} cores)\n")
        head = [f"vector, {n}, {c} core{'s' if c > 1 else ''}" for n in SIZES for c in counts]
        print("| env, plant | single env | " + " | ".join(head) + " |")
        print("|---|---:|" + "---:|" * len(head))
        for row, (_, _, _, name) in enumerate(ROWS):
            env_id, kwargs = row_kwargs(row, random)
            jump = random and name.startswith("JumpUp-v0, exact")
            rates = [single(gym.make(env_id, **kwargs), random=random, episodes=episodes if jump else None)]
            per_core = [vector_on(c, row, random, SIZES) for c in counts]
            rates += [per_core[k][i] for i in range(len(SIZES)) for k in range(len(counts))]
            print(f"| {name} | " + " | ".join(f"{r:,.0f}" for r in rates) + " |", flush=True)
    try:
        mujoco = single(gym.make("InvertedPendulum-v5"))
        print(f"\nMuJoCo InvertedPendulum-v5, single env from the same loop (random actions, resets): {mujoco:,.0f} steps/s")
        cube = mujoco_cube(episodes[0])
        print(f"\nMuJoCo, the same cube on a plane from the same loop (random actions, a reset every {episodes[0]:.0f} steps as JumpUp-v0's): {cube:,.0f} steps/s")
    except Exception as e:  # not installed
        print(f"MuJoCo: {e}", file=sys.stderr)
    print("\n| reset | reset(), us | reset(seed=...), us | of which the extension, us | the extension through the scene's fields, us |\n|---|---:|---:|---:|---:|")
    for env_id in ("cubli/Balance-v0", "cubli/EdgeBalance-v0", "cubli/JumpUp-v0"):
        print(f"| {env_id} | " + " | ".join(f"{us:.1f}" for us in reset_cost(env_id)) + " |")
    print("\n| cubli.run controller (exact plant, every step) | us per step, best of 3 |\n|---|---:|")
    for name, us in controller_cost():
        print(f"| {name} | {us:.2f} |")


if __name__ == "__main__":
    main()
