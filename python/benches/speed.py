"""Steps per second: the single env from a Python loop, the native vector env at 1, 64 and
4096 cubes, and Gymnasium's MuJoCo InvertedPendulum-v5 from the same loop when it is installed
(pip install "gymnasium[mujoco]"). Two workloads: random actions with resets (the usual
benchmark; a cube under random volts falls in some 20 steps, so resets weigh), and a still
cube (init_deg=0, zero volts: stepping only). RAYON_NUM_THREADS=1 runs the vector env on one
core. Then the cost of a Python controller in cubli.run. Prints markdown tables.

    python python/benches/speed.py
"""

import os
import sys
import time

import gymnasium as gym
import numpy as np

import cubli  # noqa: F401  (registers the environments)


def single(env, seconds=3.0, random=True):
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    acts = rng.uniform(-1, 1, (4096,) + env.action_space.shape).astype(np.float32)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for k in range(1000):
            _, _, term, trunc, _ = env.step(acts[k] if random else zero)
            if term or trunc:
                env.reset()
        n += 1000
    return n / (time.perf_counter() - start)


def vector(num_envs, seconds=3.0, random=True, **kwargs):
    env = gym.make_vec("cubli/Balance-v0", num_envs=num_envs, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (8,) + env.action_space.shape).astype(np.float32)
    if not random:
        acts[:] = 0.0
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(acts[n % 8])
        n += 1
    return n * num_envs / (time.perf_counter() - start)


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


def main():
    threads = os.environ.get("RAYON_NUM_THREADS", str(os.cpu_count()))
    rows = []
    for random, label in ((True, "random actions, resets"), (False, "still cube, stepping only")):
        kwargs = {} if random else {"init_deg": 0.0}
        rows.append((f"cubli Balance-v0 single env ({label})", single(gym.make("cubli/Balance-v0", **kwargs), random=random)))
        for n in (1, 64, 4096):
            rows.append((f"cubli vector env, {n} cubes ({label})", vector(n, random=random, **kwargs)))
    try:
        rows.append(("MuJoCo InvertedPendulum-v5 single env (random actions, resets)", single(gym.make("InvertedPendulum-v5"))))
    except Exception as e:  # not installed
        print(f"MuJoCo: {e}", file=sys.stderr)
    print(f"| env ({threads} threads) | steps/s |\n|---|---:|")
    for name, rate in rows:
        print(f"| {name} | {rate:,.0f} |")
    print("\n| cubli.run controller (exact plant, every step) | us per step, best of 3 |\n|---|---:|")
    for name, us in controller_cost():
        print(f"| {name} | {us:.2f} |")


if __name__ == "__main__":
    main()
