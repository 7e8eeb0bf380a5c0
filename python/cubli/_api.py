"""Runs and sweeps: thin wrappers over the extension, which releases the GIL while it steps."""

from __future__ import annotations

import csv as _csv
import json
import os
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from . import _args, _cubli
from ._cubli import Scene

PathLike = Union[str, "os.PathLike[str]"]


class RunResult(NamedTuple):
    """What :func:`run` returns: unpack it as ``summary, trajectory = cubli.run(...)``."""

    summary: Dict[str, Any]
    """The fields ``cubli run --json`` prints (ending, success, peak tilt, ...)."""
    trajectory: Dict[str, np.ndarray]
    """One float64 array per CSV column (``cubli.CSV_COLUMNS``), then one per signal of the
    controller (a law's telemetry, a callable's ``signals=``), one entry per record."""


def _scene(scene: Union[Scene, PathLike]) -> Scene:
    if isinstance(scene, Scene):
        return scene
    return _cubli.load_scene(os.fspath(scene))


def run(
    scene: Union[Scene, PathLike],
    controller: Union[None, str, Callable[[np.ndarray], Sequence[float]]] = None,
    plant: Optional[str] = None,
    duration: Optional[float] = None,
    pushes: Sequence[Sequence[float]] = (),
    record: Optional[PathLike] = None,
    csv: Optional[PathLike] = None,
    allow_large: bool = False,
    output: str = "volts",
    overrides: Optional[Dict[str, Any]] = None,
    input: str = "state",
    signals: Sequence[Tuple[str, str]] = (),
) -> RunResult:
    """Runs a scene, as ``cubli run`` does.

    Args:
        scene: a :class:`Scene` or the path of a scene file.
        controller: None for the scene's own; a name (``"fuzzy-pid"``, ``"pid"``, ``"lqr"``,
            ``"nonlinear"``, ``"turn"``, ``"open-loop"``); or a callable ``f(state) -> volts`` called at every control
            step with the measured state as a float64 array laid out as
            ``cubli.STATE_FIELDS`` (t s; quaternion w, x, y, z; body rates rad/s; wheel
            speeds rad/s; alpha, beta, gamma rad) and returning three wheel voltages (V,
            clipped to the supply by the drivers). Each call costs a few microseconds of
            Python on top of the callable's own work (docs/python.md). An exception in it
            ends the run and is raised again.
        output: what a callable returns: ``"volts"`` (three wheel voltages) or ``"torque"``
            (a body torque about x_B, y_B, z_B, N m, which the simulator turns into volts as
            it does a Rust controller's: the scene's saturation rule, supply and current
            limit and failed wheel; :func:`volts_for_torque` is that allocation alone).
        plant: ``"rapier"``, ``"rapier-rigid"``, ``"exact"`` or ``"paper"`` instead of the scene's.
        duration: simulated seconds instead of the scene's.
        pushes: horizontal pushes added to the scene's disturbances, each
            ``(t_s, force_n, duration_s[, azimuth_deg])`` as ``--push`` takes them.
        record: write the Rerun recording (every step) to this .rrd file.
        csv: also write the trajectory CSV here.
        input: what a callable is given: ``"state"`` (the measured state's array, above) or
            ``"counts"`` (what a firmware reads: a dict of ``t`` (s), ``imus`` (int16, one row
            per IMU: the gyro's x, y, z then the accelerometer's x, y, z registers, in its own
            axes), ``wheels`` (the encoders' 32-bit counters, wrapping) and ``front_end``
            (``gyro_lsb`` rad/s and ``accel_lsb`` m/s^2 per IMU, ``to_body``: each IMU's axes
            into B column by column or None, ``encoder_lsb`` rad, ``window`` steps, ``dt`` s)).
            Refused on a scene whose sensors give no counts.
        signals: ``(name, unit)`` of each signal the callable reports, recorded as a board's
            are (CSV columns, the summary's ``signals``, Rerun plots, the trajectory's arrays).
            The callable then returns a dict: ``{"command": (3 floats), "signals": (a value
            per name), "estimate": (w, x, y, z, wx, wy, wz)}`` (each but ``command`` optional;
            the estimate, its attitude and body rate, goes to the measured columns). The
            dict may also set the drivers: ``"modes": ["drive" | "coast" | "short"] * 3`` and
            ``"brake": (3 torques, N m)`` (on a scene with ``actuator.brake``; docs/controllers.md).
        overrides: scene fields to set first, as ``--set PATH=VALUE`` does: ``{"params.rm":
            1.7, "initial.attitude_deg": (1.0, 0.0, 0.0), "plant": "Exact"}``; a string is
            taken as RON. The summary's ``set`` lists them.
        allow_large: go ahead with a run estimated to take over 30 minutes, to write over
            10 GB or to hold over 8 GB (its trajectory arrays included), which is refused
            otherwise, as on the command line; a long run warns.

    Returns:
        ``RunResult(summary, trajectory)``. A fall is a result, not an error.

    Raises:
        SceneError: a bad scene field, with the file, line and field (a ``ValueError``).
        InputError: a bad argument (a push, a name, an output path; a ``ValueError``).
        TooLargeError: work refused as too large, with the estimate (a ``ValueError``).
        NonFiniteError: the state went non-finite (a ``RuntimeError``).
        OutputError: the CSV or the recording could not be written (a ``RuntimeError``).
        KeyboardInterrupt: Ctrl-C; the run stops within a few thousand steps.
    """
    s = _scene(scene)
    if duration is not None:
        duration = _args.real("duration", duration)
    full = []
    for k, p in enumerate(pushes):
        try:
            n = len(p)
        except TypeError:
            n = 0
        if n not in (3, 4):
            raise _cubli.InputError(
                f"pushes[{k}]={_args.shown(p)}: takes (t_s, force_n, duration_s[, azimuth_deg])"
            )
        p = tuple(_args.reals(f"pushes[{k}]", p, n))
        full.append(p if n == 4 else p + (0.0,))
    text, columns = _cubli.run(
        s,
        controller,
        plant,
        duration,
        full,
        None if record is None else os.fspath(record),
        None if csv is None else os.fspath(csv),
        allow_large,
        output,
        _overrides(overrides),
        input,
        [(str(n), str(u)) for n, u in signals],
    )
    return RunResult(json.loads(text), columns)


def _overrides(overrides: Optional[Dict[str, Any]]) -> List[Tuple[str, str]]:
    """``overrides`` as (path, RON text) pairs."""
    if overrides is None:
        return []
    if not isinstance(overrides, dict):
        raise _cubli.InputError(f"overrides={_args.shown(overrides)}: takes a dict of path: value")
    out = []
    for path, value in overrides.items():
        if not isinstance(path, str):
            raise _cubli.InputError(f"overrides: the key {_args.shown(path)} is not a path")
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, str):
            text = value
        elif isinstance(value, (int, float)):
            text = repr(float(value)) if isinstance(value, float) else str(value)
        elif isinstance(value, (list, tuple)):
            text = "(" + ", ".join(repr(float(x)) for x in _args.reals(f"overrides[{path!r}]", value, len(value))) + ")"
        elif value is None:
            text = "None"
        else:
            raise _cubli.InputError(f"overrides[{path!r}]={_args.shown(value)}: a number, a sequence of numbers, a string or None")
        out.append((path, text))
    return out


def volts_for_torque(scene: Union[Scene, PathLike], torque: Sequence[float], wheel_speeds: Sequence[float]) -> np.ndarray:
    """The wheel voltages (V) the simulator's allocation gives for a body torque.

    The allocation a Rust controller's body torque goes through, on the scene's nominal model:
    rotor torques tau = -A^T torque, the volts of eq. (8) at ``wheel_speeds`` (rad/s, wheels
    A, B, C relative to the cube), scaled to the supply and the driver's current limit by the
    scene's ``saturation`` rule, a ``failed_wheel``'s share left to the other two. ``torque`` is
    about x_B, y_B, z_B in N m. Each call's cost is in docs/python.md (`python/benches/speed.py`);
    ``run(..., output="torque")`` does the same inside the loop.
    """
    s = _scene(scene)
    torque = _args.reals("torque", torque, 3)
    wheel_speeds = _args.reals("wheel_speeds", wheel_speeds, 3)
    return np.array(_cubli.volts_for_torque(s, torque, wheel_speeds))


def _number(text: str) -> Optional[float]:
    try:
        return float(text)
    except ValueError:
        return None


def _integer(text: str) -> Optional[int]:
    try:
        return int(text)
    except ValueError:
        return None


def sweep(
    path: PathLike,
    jobs: Optional[int] = None,
    out: Optional[PathLike] = None,
    as_frame: Optional[bool] = None,
    allow_large: bool = False,
):
    """Runs a sweep file, as ``cubli sweep`` does, and returns its trials.

    Args:
        path: the sweep file (RON).
        jobs: trials at once (default: every core).
        out: the results folder (default: a fresh folder in the temporary directory); it
            holds trials.csv, summary.json and the report as the binary writes them.
        as_frame: a pandas DataFrame (default when pandas is installed) or a dict of arrays
            (numeric columns float64, the others str; empty cells NaN or "").
        allow_large: go ahead with a sweep estimated to take over 30 minutes (refused
            otherwise, as on the command line).

    Trials that could not run (their ``error`` cell says why) are no outcome: their rows
    stay, and a warning names how many.

    Raises:
        SceneError: a bad sweep file, with its file, line and field (a ``ValueError``).
        InputError: a bad argument (``jobs`` not a whole number above 0; a ``ValueError``).
        TooLargeError: work refused as too large, with the estimate (a ``ValueError``).
        KeyboardInterrupt: Ctrl-C; no trial starts after it, the finished ones stay in out.
    """
    if jobs is not None:
        jobs = _args.whole("jobs", jobs, 1)
    folder = _cubli.sweep(os.fspath(path), jobs, None if out is None else os.fspath(out), allow_large)
    with open(os.path.join(folder, "trials.csv"), newline="") as f:
        rows = list(_csv.reader(f))
    header, body = rows[0], rows[1:]
    table: Dict[str, np.ndarray] = {}
    for k, name in enumerate(header):
        cells = [r[k] for r in body]
        numbers = [_number(c) for c in cells]
        filled = [c for c in cells if c != ""]
        whole = [_integer(c) for c in cells]
        if filled and len(filled) == len(cells) and all(w is not None for w in whole):
            big = max(whole) > np.iinfo(np.int64).max
            table[name] = np.array(whole, dtype=np.uint64 if big else np.int64)
        elif filled and all(n is not None for n, c in zip(numbers, cells) if c != ""):
            table[name] = np.array([np.nan if n is None else n for n in numbers], dtype=np.float64)
        elif all(c in ("true", "false", "") for c in cells) and filled:
            table[name] = np.array([c == "true" for c in cells])
        else:
            table[name] = np.array(cells, dtype=str)
    if as_frame is None or as_frame:
        try:
            import pandas as pd
        except ImportError:
            if as_frame:
                raise
            return table
        frame = pd.DataFrame(table)
        frame.attrs["folder"] = os.fspath(folder)
        return frame
    return table
