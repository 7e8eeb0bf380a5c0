"""The package's scenes, runs and sweeps against the command line's."""

import csv
import math
import subprocess

import numpy as np
import pytest

import cubli


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: np.array([float(r[k]) for r in rows[1:]]) for k, name in enumerate(rows[0])}


def test_fields_read_and_set_by_sweep_paths(root):
    scene = cubli.load_scene(root / "scenes" / "paper-balance.ron")
    assert scene.get("initial.attitude_deg") == [5.0, -5.0, 10.0]
    assert scene.get("initial.attitude_deg[2]") == 10.0
    scene.set("true_params.m", 1.5)
    assert scene.get("true_params.m") == 1.5
    scene.set("initial.attitude_deg", [1.0, 2.0, 3.0])
    assert scene.get("initial.attitude_deg.1") == 2.0
    pushed = cubli.load_scene(root / "scenes" / "push-once.ron")
    pushed.set("disturbances[0].force.magnitude", 3.0)
    assert math.isclose(pushed.get("disturbances[0].force.magnitude"), 3.0)


def test_bad_paths_and_values_raise_with_file_line_and_field(root):
    path = root / "scenes" / "paper-balance.ron"
    scene = cubli.load_scene(path)
    with pytest.raises(cubli.SceneError, match=r"paper-balance\.ron: field `true_params\.mm` .*no field `mm`"):
        scene.set("true_params.mm", 1.0)
    line = next(k for k, l in enumerate(path.read_text().splitlines(), 1) if "v_max" in l)
    with pytest.raises(ValueError, match=rf"paper-balance\.ron:{line}: field `params\.v_max`: must be positive"):
        scene.set("params.v_max", -1.0)
    assert scene.get("params.v_max") == 24.0, "a refused value leaves the scene as it was"
    with pytest.raises(ValueError, match=r"field `params\.m`.*must be finite, got NaN"):
        scene.set("params.m", float("nan"))
    with pytest.raises(ValueError, match="index 7 of a list of 3"):
        scene.get("initial.attitude_deg[7]")
    # Fields a scene file may leave out at their defaults are read and set like any other.
    assert scene.get("saturation") == "Scale" and scene.get("precision") == "F64"
    tilted = scene.with_values([("saturation", "TiltFirst")])
    assert tilted.get("saturation") == "TiltFirst" and scene.get("saturation") == "Scale"
    with pytest.raises(cubli.SceneError, match=r"missing\.ron"):
        cubli.load_scene(root / "scenes" / "missing.ron")
    with pytest.raises(cubli.InputError, match="DURATION_S must be above 0"):
        cubli.run(scene, pushes=[(0.1, 5.0, 0.0)])
    with pytest.raises(cubli.InputError, match="plant"):
        cubli.run(scene, plant="bullet")
    # The controller argument: a name or a callable, anything else said so.
    with pytest.raises(cubli.InputError, match=r"controller 3: expected fuzzy-pid, pid, lqr, nonlinear, turn, open-loop or a callable"):
        cubli.run(scene, controller=3)
    with pytest.raises(cubli.InputError, match=r"controller \"jump-up\""):
        cubli.run(scene, controller="jump-up")
    # Bad input is a ValueError, a failed run a RuntimeError: each kind a class of its own.
    for bad in (cubli.SceneError, cubli.InputError, cubli.TooLargeError):
        assert issubclass(bad, ValueError) and bad.__module__ == "cubli"
    for failed in (cubli.NonFiniteError, cubli.LinkError, cubli.OutputError, cubli.TrialsFailedError):
        assert issubclass(failed, RuntimeError) and not issubclass(failed, ValueError)


def test_bad_arguments_are_input_errors_naming_the_argument(root):
    """Each an InputError that names the argument and what it takes, its value cut to a line."""
    import gymnasium as gym

    from cubli.envs import CubliEnv, CubliVectorEnv

    scene = cubli.load_scene(root / "scenes" / "paper-balance.ron")
    huge = 10**400
    cases = [
        (lambda: cubli.sweep("no-such-sweep.ron", jobs=-1), r"jobs=-1: takes a whole number, at least 1"),
        (lambda: cubli.sweep("no-such-sweep.ron", jobs=2.5), r"jobs=2\.5: takes a whole number"),
        (lambda: cubli.run(scene, duration=huge), r"duration=10000.*\(401 characters\): takes a number within"),
        (lambda: cubli.run(scene, pushes=[(0.1, huge, 0.1)]), r"pushes\[0\]\[1\]=10000.*\(401 characters\)"),
        (lambda: cubli.run(scene, pushes=[5]), r"pushes\[0\]=5: takes \(t_s, force_n, duration_s"),
        (lambda: scene.set("params.m", huge), r"10000.*\(401 characters\): a field takes a number"),
        (lambda: cubli.volts_for_torque(scene, [1, 2], [0, 0, 0]), r"torque=\[1, 2\]: takes 3 numbers, got 2"),
        (lambda: gym.make("cubli/Balance-v0", randomize={3: 1.0}), r"randomize: the key 3 takes a field path"),
        (lambda: CubliEnv(randomize={"params.m": huge}), r"randomize\['params\.m'\]=10000.*\(401 characters\)"),
        (lambda: CubliEnv(init_deg=huge), r"init_deg=10000.*\(401 characters\)"),
        (lambda: CubliEnv(width=-3), r"width=-3: takes a whole number, at least 1"),
        (lambda: CubliVectorEnv(num_envs=-1), r"num_envs=-1: takes a whole number, at least 1"),
        (lambda: CubliVectorEnv(num_envs=huge), r"num_envs=10000.*\(401 characters\)"),
    ]
    for call, pattern in cases:
        with pytest.raises(cubli.InputError, match=pattern) as e:
            call()
        assert len(str(e.value)) < 200, str(e.value)


def test_a_command_gone_non_finite_raises_and_keeps_the_rows(root, tmp_path):
    """As ``cubli run`` exits 1: ``NonFiniteError`` names the step, and the CSV keeps the rows."""
    scene = cubli.load_scene(root / "scenes" / "paper-balance.ron")
    out = tmp_path / "nf.csv"

    def blows_up(state):
        return [float("nan")] * 3 if state[0] > 0.0045 else [0.0] * 3

    with pytest.raises(cubli.NonFiniteError, match=r"non-finite at t = 0\.005 s \(step 5\); .*rows up to the last"):
        cubli.run(scene, controller=blows_up, duration=0.1, csv=out)
    assert len(out.read_text().splitlines()) == 1 + 5


@pytest.mark.parametrize("name", ["paper-balance.ron", "push-once.ron", "sensing-mahony.ron"])
def test_the_trajectory_equals_the_binarys_csv(root, binary, tmp_path, name):
    path = root / "scenes" / name
    out = tmp_path / "run.csv"
    done = subprocess.run(
        [binary, "run", path, "--no-rerun", "--csv", out, "--json"], capture_output=True, text=True, check=True
    )
    expected = read_csv(out)
    summary, trajectory = cubli.run(cubli.load_scene(path))
    # The fixed columns, then the controller's signals (a law's telemetry), as the CSV has them.
    assert list(trajectory) == list(expected)
    assert list(trajectory)[: len(cubli.CSV_COLUMNS)] == list(cubli.CSV_COLUMNS)
    assert "kp_alpha" in trajectory
    for column, values in expected.items():
        assert np.array_equal(trajectory[column], values, equal_nan=True), column
    import json

    binary_summary = json.loads(done.stdout)
    for key in ("ending", "success", "peak_tilt_deg", "final_tilt_deg", "peak_volts", "energy_residual_j"):
        assert summary[key] == binary_summary[key], key


def test_a_python_controller_is_called_each_control_step_and_its_errors_are_raised():
    scene = cubli.default_scene("balance")
    scene.set("initial.attitude_deg", [4.0, -3.0, 0.0])
    lqr_summary, lqr = cubli.run(scene, controller="lqr", duration=2.0)
    assert lqr_summary["ending"] == "completed"
    dt = scene.dt
    volts = np.stack([lqr["vcA"], lqr["vcB"], lqr["vcC"]], axis=1)
    calls = []

    names = cubli.STATE_FIELDS
    states = []

    def replay(state):
        calls.append(state[0])
        states.append(np.array(state))
        return volts[int(round(state[0] / dt))]

    summary, trajectory = cubli.run(scene, controller=replay, duration=2.0)
    assert summary["controller"] == "python"
    # Called at every control step (every 4th physics step here), with the state at its time.
    assert len(calls) == int(round(2.0 / dt / scene.control_every)) + 1
    assert np.allclose(np.diff(calls), dt * scene.control_every)
    # The LQR's commands given back from Python drive the plant to the same states.
    for column in ("qw", "qx", "qy", "qz", "OmA", "OmB", "OmC"):
        assert np.array_equal(trajectory[column], lqr[column]), column
    # Each of the state's fields is the trajectory's column of that name at the call's step
    # (the scene's sensing is perfect).
    assert len(names) == len(states[0])
    rows = np.round(np.array(calls) / dt).astype(int)
    for k, name in enumerate(names):
        assert np.array_equal(np.stack(states)[:, k], trajectory[name][rows]), name
    with pytest.raises(ZeroDivisionError):
        cubli.run(scene, controller=lambda s: [1 / 0, 0, 0], duration=0.1)
    # A reply that is not three numbers says what a reply is.
    for reply, got in [([0.0, 0.0], "2 values"), (None, "None"), ("1,2,3", "the string 1,2,3")]:
        with pytest.raises(ValueError, match=rf"must return three wheel voltages as floats.*returned {got}"):
            cubli.run(scene, controller=lambda s, r=reply: r, duration=0.1)


def test_a_sweep_returns_its_trials(root, tmp_path):
    sweep = tmp_path / "sweep.ron"
    sweep.write_text(
        f'(scene: "{root}/scenes/gym/balance.ron", controllers: [Lqr, Pid], duration: Some(1.0),\n'
        ' axes: [(path: "initial.attitude_deg.0", values: List([2.0, 6.0, 10.0]))])\n'
    )
    trials = cubli.sweep(sweep, jobs=2, out=tmp_path / "out", as_frame=False)
    assert len(trials["trial"]) == 6
    assert set(trials["controller"]) == {"lqr", "pid"}
    assert trials["survived"].dtype == bool
    assert (tmp_path / "out" / "summary.json").exists()
    bad = tmp_path / "bad.ron"
    bad.write_text(sweep.read_text().replace("initial.attitude_deg.0", "initial.attitude_dgg.0"))
    with pytest.raises(ValueError, match=r"bad\.ron:2: field `axes\[0\]\.path`"):
        cubli.sweep(bad)


def test_a_recording_is_written(tmp_path):
    path = tmp_path / "run.rrd"
    summary, _ = cubli.run(cubli.default_scene("balance"), duration=0.2, record=path)
    assert summary["recording"] == str(path)
    assert path.stat().st_size > 1000


def test_the_gil_is_released_while_rust_steps():
    import threading

    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)

    scene = cubli.default_scene("paper-balance")  # Rapier: some seconds of stepping
    t = threading.Thread(target=count)
    t.start()
    before = len(ticks)
    cubli.run(scene, duration=2.0)
    during = len(ticks) - before
    stop.set()
    t.join()
    assert during > 1000, f"the other thread ran {during} times while the run stepped"


@pytest.mark.parametrize("call", ["run", "sweep"])
def test_ctrl_c_stops_a_long_call(root, tmp_path, call):
    import signal
    import sys
    import time

    if call == "run":
        code = f"import cubli; cubli.run(cubli.load_scene({str(root / 'scenes' / 'paper-balance.ron')!r}), duration=600.0)"
    else:
        sweep = tmp_path / "long.ron"
        sweep.write_text(
            f'(scene: "{root}/scenes/paper-balance.ron", controllers: [Lqr], duration: Some(20.0),\n'
            ' axes: [(path: "initial.attitude_deg.0", values: Range(from: 0.0, to: 10.0, count: 40))])\n'
        )
        code = f"import cubli; cubli.sweep({str(sweep)!r}, out={str(tmp_path / 'out')!r})"
    child = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    assert child.poll() is None, child.stderr.read()
    sent = time.perf_counter()
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=60)
    waited = time.perf_counter() - sent
    assert "KeyboardInterrupt" in err, err
    assert waited < 30, f"stopped {waited:.1f} s after Ctrl-C"
    if call == "sweep":
        rows = (tmp_path / "out" / "trials.csv").read_text().splitlines()
        assert len(rows) < 41, "no trial started after Ctrl-C"


def test_an_input_is_never_an_output(root, tmp_path):
    scene_path = tmp_path / "scene.ron"
    scene_path.write_text((root / "scenes" / "gym" / "balance.ron").read_text())
    before = scene_path.read_text()
    scene = cubli.load_scene(scene_path)
    with pytest.raises(ValueError, match="csv"):
        cubli.run(scene, duration=0.1, csv=scene_path)
    with pytest.raises(ValueError):
        cubli.run(scene, duration=0.1, csv=tmp_path / "a.csv", record=tmp_path / "a.csv")
    assert scene_path.read_text() == before


def test_choices_are_set_by_name_and_numbers_are_told_as_written(root):
    scene = cubli.load_scene(root / "scenes" / "paper-balance.ron")
    scene.set("plant", "Exact")
    assert scene.plant == "exact"
    # Also as the command line and plant= name them.
    scene.set("plant", "rapier-rigid")
    assert scene.get("plant") == "RapierRigid" and scene.plant == "rapier-rigid"
    scene.set("plant", "exact")
    assert scene.plant == "exact"
    with pytest.raises(ValueError, match="plant"):
        scene.set("plant", "Bullet")
    with pytest.raises(ValueError, match="plant"):
        scene.set("plant", "rapier rigid")
    with pytest.raises(ValueError, match=r"takes a number or a vector, not the name Heavy"):
        scene.set("params.m", "Heavy")
    for path in ("params.m", "params.l", "true_params.m"):
        with pytest.raises(ValueError) as e:
            scene.set(path, 1e308)
        assert "0" * 20 not in str(e.value), str(e.value)
    with pytest.raises(ValueError, match=r"dt = 1e308 s"):
        scene.set("dt", 1e308)


def test_runs_too_large_for_the_machine_are_refused_up_front():
    scene = cubli.default_scene("balance")
    with pytest.raises(cubli.TooLargeError, match=r"refusing to start.*returned trajectory.*allow_large=True"):
        cubli.run(scene, duration=1e6)


def test_a_sweep_with_trials_that_could_not_run_warns(root, tmp_path):
    sweep = tmp_path / "combined.ron"
    # Each value alone is valid; together they put the centre of mass too far out.
    sweep.write_text(
        f'(scene: "{root}/scenes/push-once.ron", controllers: [Lqr], duration: Some(1.2), plant: Some(Exact),\n'
        ' axes: [(path: "params.m", values: List([1.4, 1.8])), (path: "params.l", values: List([0.135, 0.14]))])\n'
    )
    with pytest.warns(UserWarning, match=r"1 trials could not run.*m l\^2"):
        trials = cubli.sweep(sweep, out=tmp_path / "out", as_frame=False)
    assert list(trials["ending"]).count("failed") == 1


def _pd_torque(state):
    """A PD on the attitude angles, as a body torque (N m): alpha, beta at 11, 12, rates 5..7."""
    angles, rates = state[11:14], state[5:8]
    return [-(0.9 * angles[0] + 0.08 * rates[0]), -(0.9 * angles[1] + 0.08 * rates[1]), -0.02 * rates[2]]


def test_a_python_torque_controller_is_allocated_as_a_rust_one():
    """The body torque a callable returns with output="torque" goes through the simulator's
    allocation: the same run, bit for bit, as the callable that allocates it itself with
    volts_for_torque; and it balances."""
    scene = cubli.default_scene("balance")
    _, by_torque = cubli.run(scene, controller=_pd_torque, output="torque", duration=2.0)
    _, by_volts = cubli.run(
        scene, controller=lambda s: cubli.volts_for_torque(scene, _pd_torque(s), s[8:11]), duration=2.0
    )
    for name in ("alpha", "beta", "OmA", "vA"):
        assert np.array_equal(by_torque[name], by_volts[name]), name
    assert abs(by_torque["alpha"][-1]) < np.radians(1) and abs(by_torque["beta"][-1]) < np.radians(1)
    with pytest.raises(ValueError, match="expected \"volts\" or \"torque\""):
        cubli.run(scene, controller=_pd_torque, output="amps")
    with pytest.raises(ValueError, match="a body torque"):
        cubli.run(scene, controller=lambda s: [0.0, 0.0], output="torque")


def test_volts_for_torque_inverts_the_motor_law():
    """Below the supply, the volts put the rotor torques -A^T torque on the wheels:
    Kt (v - Kb Omega) / Rm = tau, at any wheel speeds."""
    scene = cubli.default_scene("paper-balance")
    p = {k: scene.get(f"params.{k}") for k in ("kt", "kb", "rm")}
    omega = np.array([30.0, -12.0, 5.0])
    torque = np.array([0.02, -0.01, 0.005])
    v = cubli.volts_for_torque(scene, torque, omega)
    rotor = p["kt"] * (v - p["kb"] * omega) / p["rm"]
    s3, s2, s6 = np.sqrt(3), np.sqrt(2), np.sqrt(6)
    a = np.array([[np.sqrt(2 / 3), -1 / s6, -1 / s6], [0.0, 1 / s2, -1 / s2], [1 / s3, 1 / s3, 1 / s3]])
    assert np.allclose(-a @ rotor, torque, rtol=1e-12, atol=1e-15)


def test_overrides_set_fields_as_the_command_line_set_does(root):
    """``run(..., overrides=)`` is ``--set``: the field acts, the summary lists it, and a path
    that is not there is refused naming it."""
    path = root / "scenes" / "paper-balance.ron"
    plain = cubli.run(path, plant="exact", duration=0.1)
    set_ = cubli.run(path, plant="exact", duration=0.1, overrides={"params.rm": 1.7, "initial.attitude_deg": (1.0, 0.0, 0.0)})
    assert plain.summary["set"] == []
    assert set_.summary["set"] == [["params.rm", "1.7"], ["initial.attitude_deg", "(1.0, 0.0, 0.0)"]]
    assert plain.summary["peak_tilt_deg"] != set_.summary["peak_tilt_deg"]
    with pytest.raises(cubli.SceneError, match=r"--set params\.rmm=1\.7: no field `rmm` in params; did you mean `rm`\?"):
        cubli.run(path, plant="exact", duration=0.1, overrides={"params.rmm": 1.7})
    with pytest.raises(cubli.InputError, match="overrides"):
        cubli.run(path, plant="exact", duration=0.1, overrides=[("params.rm", 1.7)])


LOGGING_PEER = r'''
import struct, sys, zlib
IN, OUT = sys.stdin.buffer, sys.stdout.buffer
log = open(sys.argv[1], "w")
def frame():
    last = b""
    while True:
        b = IN.read(1)
        if not b:
            sys.exit(0)
        if last == b"\xb1" and b == b"\xc0":
            break
        last = b
    head = IN.read(6)
    _, kind, seq, n = struct.unpack("<BBHH", head)
    return kind, seq, IN.read(n) + IN.read(4)[:0]
def send(kind, seq, payload):
    body = struct.pack("<BBHH", 3, kind, seq, len(payload)) + payload
    OUT.write(b"\xb1\xc0" + body + struct.pack("<I", zlib.crc32(body))); OUT.flush()
n = 0
while True:
    kind, seq, p = frame()
    if kind == 1:
        n = p[68 + 24]
        send(0x81, seq, struct.pack("<BBIB", 0, 0, 0, 0))
    else:
        if p[0] & 1:
            counts = struct.unpack_from(f"<{6 * n}h3i", p, 13)
            log.write(" ".join(map(str, counts)) + "\n"); log.flush()
        send(0x82, seq, struct.pack("<B6fI7f", 1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0))
'''


def test_a_callable_on_counts_gets_what_a_board_gets_and_its_signals_are_recorded(root, binary, tmp_path):
    """``input="counts"`` gives a callable the registers and counters a firmware reads, the same
    numbers a process on ``--input counts`` is sent for the same run; its ``signals=`` are
    recorded (the trajectory's arrays, the summary) and its estimate is the measured state."""
    scene = root / "scenes" / "hobby-cube.ron"
    seen = []

    def firmware(c):
        assert c["imus"].dtype == np.int16 and c["imus"].shape == (1, 6)
        assert c["front_end"]["encoder_lsb"] == pytest.approx(2 * math.pi / 400)
        seen.append([*c["imus"][0], *c["wheels"]])
        gyro = c["imus"][0][:3] * c["front_end"]["gyro_lsb"][0]
        return {"command": (0.0, 0.0, 0.0), "signals": (gyro[0], float("nan")), "estimate": (1, 0, 0, 0, 0, 0, 0)}

    run = cubli.run(scene, controller=firmware, input="counts", duration=0.2,
                    signals=[("gyro_x", "rad/s"), ("nothing", "")])
    peer = tmp_path / "peer.py"
    peer.write_text(LOGGING_PEER)
    log = tmp_path / "counts.txt"
    out = subprocess.run([str(binary), "run", str(scene), "--no-rerun", "--duration", "0.2",
                          "--controller-process", f"python3 {peer} {log}", "--input", "counts"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    sent = [[int(x) for x in line.split()] for line in log.read_text().splitlines()]
    n = min(len(seen), len(sent))
    assert n >= 20 and seen[:n] == sent[:n]
    assert run.trajectory["gyro_x"].shape == run.trajectory["t"].shape
    assert np.isnan(run.trajectory["nothing"]).all()
    gyro = next(s for s in run.summary["signals"] if s["name"] == "gyro_x")
    assert gyro["unit"] == "rad/s" and gyro["nan"] == 0
    assert np.abs(run.trajectory["alpha_meas"][1:]).max() == 0.0  # its estimate: upright
    with pytest.raises(cubli.InputError, match=r'input="counts": .*paper-balance.ron has no `sensors`'):
        cubli.run(root / "scenes" / "paper-balance.ron", controller=firmware, input="counts")
    with pytest.raises(cubli.InputError, match="repeats channel 0"):
        cubli.run(scene, controller=firmware, input="counts", signals=[("a", ""), ("a", "")])
    with pytest.raises(ValueError, match=r"\"signals\" \(one per name in signals=\)"):
        cubli.run(scene, controller=firmware, input="counts", duration=0.05, signals=[("a", "")])


def test_a_callable_sets_its_drivers_modes_and_a_brake_it_does_not_have_is_refused(tmp_path):
    """``{"command": ..., "modes": [...]}``: a coasting wheel of a held cube keeps its speed, a
    shorted one slows as the driven one does not; a brake on a cube without one is refused."""
    path = tmp_path / "held.ron"
    path.write_text("(plant: Exact, duration: 0.3, initial: (held_s: 1.0, wheel_speeds: (300.0, 300.0, 300.0)))")

    def modes(state):
        return {"command": (24.0, 24.0, 24.0), "modes": ["coast", "short", "drive"]}

    run = cubli.run(path, controller=modes)
    om = [run.trajectory[c] for c in ("OmA", "OmB", "OmC")]
    assert np.all(om[0] == 300.0)
    assert om[1][-1] < 0.8 * 300.0 and om[2][-1] > 300.0
    with pytest.raises(ValueError, match=r'the mode "off"'):
        cubli.run(path, controller=lambda s: {"command": (0, 0, 0), "modes": ["off", "drive", "drive"]})
    with pytest.raises(ValueError, match=r"the scene's brake holds 0 N m"):
        cubli.run(path, controller=lambda s: {"command": (0, 0, 0), "brake": (1.0, 0.0, 0.0)})
