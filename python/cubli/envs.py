"""Gymnasium environments of the cube: ``cubli/Balance-v0``, ``cubli/EdgeBalance-v0``,
``cubli/JumpUp-v0``, ``cubli/Fall-v0`` (from the corner on the floor, lowered onto the edge
along a_A and held there) and ``cubli/Walk-v0`` (rolled face by face to a target on the floor),
registered on import.

Every environment is a scene (a shipped default, or ``scene=`` of your own): plant, support,
sensors, drivers, disturbances and model mismatch all come from it, and one environment step
is one control period of the scene (``dt * control_every``; 4 ms in the defaults, 2 ms in
Walk-v0, whose baseline does not catch the rising cube on an edge through its 10 A driver at
4 ms). The plant of the defaults is the exact model: Balance-v0 and EdgeBalance-v0 on the
pivot and the hinge (a vertex reaching the floor ends the episode), JumpUp-v0, Fall-v0 and
Walk-v0 on the floor with its own contacts (the eight vertices against the plane, Coulomb
friction, one sub-step a physics step); ``plant=`` sets another (``"rapier"``, the multibody,
and ``"rapier-rigid"``, one Rapier body with the wheels as rotors inside it, are the
references for contact; ``"paper"`` has no floor).

Observation (float32, 9): what the robot's controller would have, each component divided by
its scale (``scaled=True``, the default; ``scaled=False`` gives the unscaled form, in the units
below). ``observe="measured"`` (default) gives the measured state (the estimate, with
``sensors`` in the scene):

| index | name | what | unit | range | scale |
|---|---|---|---|---|---|
| 0 | alpha | attitude, roll about x (R = Rz(gamma) Ry(beta) Rx(alpha)) | rad | (-pi, pi] | theta_s |
| 1 | beta | attitude, pitch about y | rad | [-pi/2, pi/2] | theta_s |
| 2 | gamma | attitude, yaw about z | rad | (-pi, pi] | theta_s |
| 3 | wx | body rate about x_B | rad/s | unbounded | omega_s |
| 4 | wy | body rate about y_B | rad/s | unbounded | omega_s |
| 5 | wz | body rate about z_B (the main diagonal) | rad/s | unbounded | omega_s |
| 6 | OmA | wheel A's speed relative to the cube | rad/s | about +-(v_max / Kb) | Omega_s |
| 7 | OmB | wheel B's speed | rad/s | as above | Omega_s |
| 8 | OmC | wheel C's speed | rad/s | as above | Omega_s |

``observe="raw"`` (needs ``sensors``) gives instead the gyro (0-2, rad/s, scale omega_s), the
specific force (3-5, m/s^2, in the IMU's frame B, scale g) and the encoders' wheel speeds (6-8,
rad/s, scale Omega_s). The names, in order: ``cubli.OBSERVATION_FIELDS``.

The scales are those of a fall through the task's angle scale theta_s from rest at the balance,
from the scene's nominal ``params``: theta_s is the reward's e_ref where that is an angle (10
deg for Balance and EdgeBalance, 54.7 deg for JumpUp, 40 deg for Fall) and 90 deg for Walk (a
roll onto the next face); omega_s = sqrt(2 m g l (1 - cos theta_s) / Ix) is the rate the cube
reaches in that fall (1.27 rad/s for Balance's default cube, 6.72 for JumpUp); Omega_s =
Ix omega_s / Iw is the wheel speed whose momentum matches it (28.5 and 150 rad/s). Under random
actions and under the baseline every scaled component stays within a few units, where the
unscaled wheel speeds reach hundreds of rad/s beside attitudes of hundredths of a radian.
``env.observation_scale`` holds the divisors (ones with ``scaled=False``), so ``obs *
env.observation_scale`` is the unscaled observation.

The balance point: Balance-v0 and JumpUp-v0 end on the corner, upright, where every component
is 0 (but gamma, the yaw, which the balance leaves free); EdgeBalance-v0 balances on the edge,
where alpha, beta, gamma are those of the edge balance (beta near 0.615 rad unscaled), and so
does Fall-v0 at its end. ``env.equilibrium`` is the observation (in the env's form, scaled or
not) at the task's balance at rest; ``relative=True`` gives the observation less it, so that 0
is the balance for every task (and a linear policy needs no bias).

Action (float32 in [-1, 1]): three wheel voltages as a share of the supply (``params.v_max``);
the jump-up adds three brake channels (a brake holds the scene's brake torque while its
channel is above 0.5, so that an action near 0 brakes nothing). Any float is accepted and acts as ``c = clip(action, -1, 1)``, a NaN
entry as 0 (no volts, brake off).

| index | what | unit | range |
|---|---|---|---|
| 0-2 | volts on wheels A, B, C, over v_max | 1 | [-1, 1] |
| 3-5 | JumpUp-v0 and Walk-v0 only: brakes on wheels A, B, C (on above 0.5) | 1 | [-1, 1] |

Reward per step: ``1 - min(e / e_ref, 1)**2 - 0.001 * mean(c**2)``, where e is the distance
from the balance (the tilt of the main diagonal on the corner, the angle about the edge on an
edge), e_ref is 10 deg (Balance, EdgeBalance), 54.7 deg (JumpUp: a face) or 40 deg (Fall: the
corner is 35.3 deg from the edge balance), and c is the
clipped action with a NaN entry counted as 1 (asking beyond the supply costs what full scale
costs, no more). It lies in [-0.001, 1] while the state is finite, whatever the action, so
falling never pays; it is -1 on the step the state went non-finite (which ends the episode).
Walk-v0 lies on face B with its sides turned to +-x and +-y, and its target is four sides
(0.62 m) along +x from where its centre starts: its e is the centre's floor distance from the
target (m, ``info["target_distance_m"]``) and e_ref that distance at the start, so the balance
term grows from 0 to 1 as the cube rolls there. The observation carries no position: a policy
walks by the attitude it sees. An episode is 4000 steps (8 s; the baseline's four steps take
7.8 s).

Termination: the scene's stop rule says the cube fell (a vertex reached the floor on the pivot
or the edge; lying on a face on the floor, unless the episode started there, as the jump-up
does, and the walk), or the state went non-finite. Truncation: ``max_episode_steps`` (1000 by default, 4000 for Walk-v0;
``gymnasium.make`` adds the TimeLimit wrapper).

Resets draw from the environment's ``np_random`` only: the initial attitude (Balance: alpha
and beta uniform in +-``init_deg`` about the scene's, 5 deg; EdgeBalance: the angle about the
edge, +-3 deg; JumpUp and Walk: nothing; Fall: alpha and beta within +-1 deg), the fields of ``randomize`` and the scene's seed (sensor
noise, random disturbances). So ``reset(seed=s)`` repeats an episode bit for bit.

``info``: t (s), tilt_deg, balance_error_deg (Walk: off lying flat on a face),
target_distance_m (Walk: the centre from its target; 0 for the others), wheel_speed (rad/s),
current (A), volts (V), disturbances_active (indices of the scene's disturbances acting), the
reward's terms
reward_balance (``1 - min(e / e_ref, 1)**2``) and reward_effort (``-0.001 * mean(c**2)``; their
sum is the reward while the state is finite), two shaping terms: reward_edge (``1 -
min(edge_error / 45 deg, 1)**2``: 1 balanced on an edge, 0 lying on a face; edge_error_deg is
the angle between the vertical and where it points at the nearest edge balance on an edge
through O) and reward_corner (``1 - min(tilt / 10 deg, 1)**2``, Balance-v0's balance term: 1
balanced on the corner, 0 beyond 10 deg), added to the reward with the weights ``shaping``
gives (``{"edge": w, "corner": v}``, 0 by default), ending; after a reset also the episode's
disturbance events (start s, end s, label).

Learning the jump-up: the reward pays for nearing the corner from the face on, but the
jump needs a spun wheel braked at once, which random actions rarely find, and the reward is
flat near the corner (10 deg off it still pays 0.97). Two options help: ``curriculum=p``
starts the share p of episodes part way along the baseline's own jump (on the face spinning
up, rising, on the edge, rising to the corner; its true state at a control step drawn
uniformly), and ``shaping`` pays for the edge (halfway, on its own) and for holding the
corner within a few degrees.
"""

from __future__ import annotations

import itertools
import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _args, _cubli
from ._cubli import Scene

#: Settings of each task (defined once, in the extension): its default scene, the balance
#: error that costs a whole step's reward, brake channels, the baseline controller, what a
#: reset draws of the start ("attitude", "edge-angle" or None) and that draw's default reach.
TASKS: Dict[str, Dict[str, Any]] = _cubli.TASKS

#: The names of each observation's components, in order, by ``observe``.
OBSERVATION_FIELDS: Dict[str, List[str]] = _cubli.OBSERVATION_FIELDS

Randomize = Dict[str, Union[float, Sequence[float], Tuple[Any, ...]]]

#: A ``("normal", mean, sd)`` draw is truncated to ``mean +- NORMAL_REACH * sd`` (drawn again
#: beyond it), and both ends are checked against the scene when the env is made.
NORMAL_REACH = 4.0

#: The most combinations of the randomize rules' ends an env builds when it is made.
PLANT_PROBES = 256


def _load(scene: Union[None, Scene, str, "os.PathLike[str]"], default: str) -> Scene:
    if scene is None:
        return _cubli.default_scene(default)
    if isinstance(scene, Scene):
        return scene
    return _cubli.load_scene(os.fspath(scene))



def _read_only(a: np.ndarray) -> np.ndarray:
    """``a`` with writing refused: an env hands out what its observations depend on."""
    a.flags.writeable = False
    return a

class _Draws:
    """What a reset draws, from one generator, in a fixed order: the initial state, then each
    randomized field in the order given, then the scene's seed."""

    def __init__(
        self,
        task: str,
        scene: Scene,
        init_deg: Optional[float],
        randomize: Optional[Randomize],
        check: Callable[[Sequence[Tuple[str, Any]]], None],
    ):
        self.task = task
        self.init_deg = TASKS[task]["init_deg"] if init_deg is None else _args.real("init_deg", init_deg)
        if not self.init_deg >= 0.0:
            raise _cubli.InputError(f"init_deg={_args.shown(init_deg)}: takes a finite number at or above 0")
        self.start = TASKS[task]["start"]
        if self.start == "attitude":
            self.attitude = [float(x) for x in scene.get("initial.attitude_deg")]
        elif self.start == "edge-angle":
            pose = scene.get("initial.pose")
            if not (isinstance(pose, dict) and "Edge" in pose):
                raise ValueError(f"{scene.source}: the edge task needs `initial.pose: Edge(wheel, deg)`")
            self.edge_deg = float(pose["Edge"][1])
        self.fields: List[Tuple[str, Tuple[Any, ...]]] = []
        self.curriculum, self.path = 0.0, []
        drawn = {"seed": "the scene's seed is drawn at every reset from the env's np_random (seed the env: reset(seed=...))"}
        if self.init_deg > 0 and self.start == "attitude":
            drawn["initial.attitude_deg"] = f"the start is drawn at every reset (init_deg={self.init_deg}); pass init_deg=0 to randomize it yourself"
        if self.init_deg > 0 and self.start == "edge-angle":
            drawn["initial.pose"] = f"the edge angle is drawn at every reset (init_deg={self.init_deg}); pass init_deg=0 to randomize it yourself"
        for path, spec in (randomize or {}).items():
            if not isinstance(path, str):
                raise _cubli.InputError(
                    f"randomize: the key {_args.shown(path)} takes a field path, a str such as 'true_params.m'"
                )
            norm = path.replace("[", ".").replace("]", "").replace("..", ".")
            for over, why in drawn.items():
                if norm == over or norm.startswith(over + "."):
                    raise ValueError(f"randomize[{path!r}]: the env sets this field: {why}")
            rule = self._rule(path, spec)
            for probe in self._probes(rule):
                scene.with_values([(path, probe)])  # raises ValueError with file, line, field
            self.fields.append((path, rule))
        self._check_plant(check)

    def _check_plant(self, check: Callable[[Sequence[Tuple[str, Any]]], None]) -> None:
        """Builds the cube as a reset does for every combination of the values the rules can
        draw (up to ``PLANT_PROBES`` of them): a plant's limits can hang on several fields at
        once (a mass with a rotor inertia), which no field's own check sees."""
        values = [[(path, v) for v in self._probes(rule)] for path, rule in self.fields]
        if not values:
            return
        for combo in itertools.islice(itertools.product(*values), PLANT_PROBES):
            try:
                check(list(combo))
            except _cubli.SceneError as e:
                drawn = ", ".join(f"{p}={_args.shown(v)}" for p, v in combo)
                raise _cubli.SceneError(f"randomize can draw {drawn}, which the plant cannot take: {e}") from None

    @staticmethod
    def _rule(path: str, spec: Any) -> Tuple[Any, ...]:
        name = f"randomize[{path!r}]"
        if isinstance(spec, (int, float)):
            return ("constant", _args.real(name, spec))
        if isinstance(spec, tuple) and spec and isinstance(spec[0], str):
            kind = spec[0]
            if kind in ("uniform", "normal") and len(spec) == 3:
                a, b = _args.real(f"{name}[1]", spec[1]), _args.real(f"{name}[2]", spec[2])
                if kind == "uniform" and a > b:
                    raise ValueError(f"randomize[{path!r}]: {spec}: low above high")
                if kind == "normal" and b < 0:
                    raise ValueError(f"randomize[{path!r}]: {spec}: negative standard deviation")
                return (kind, a, b)
            if kind == "choice" and len(spec) == 2 and len(spec[1]) > 0:
                return ("choice", list(spec[1]))
        if isinstance(spec, (list, np.ndarray)):
            return ("constant", [_args.real(f"{name}[{k}]", x) for k, x in enumerate(spec)])
        raise ValueError(
            f"randomize[{path!r}]: {_args.shown(spec)}: expected a value, ('uniform', low, high), "
            "('normal', mean, sd) or ('choice', [values])"
        )

    @staticmethod
    def _probes(rule: Tuple[Any, ...]) -> List[Any]:
        kind = rule[0]
        if kind == "constant":
            return [rule[1]]
        if kind == "uniform":
            return [rule[1], rule[2]]
        if kind == "normal":
            m, sd = rule[1], rule[2]
            return [m - NORMAL_REACH * sd, m, m + NORMAL_REACH * sd]
        return list(rule[1])

    def follow(self, curriculum: float, path: List[List[Tuple[str, Any]]]) -> None:
        """Starts the share ``curriculum`` of the episodes at a step of ``path`` (each step's
        ``initial`` fields), drawn uniformly."""
        self.curriculum, self.path = curriculum, path

    def draw(self, rng: np.random.Generator) -> Tuple[List[Tuple[str, Any]], int]:
        out: List[Tuple[str, Any]] = []
        if self.curriculum > 0.0:
            # Both numbers are drawn at every reset, so the share does not shift later draws.
            u, k = rng.random(), int(rng.integers(len(self.path)))
            if u < self.curriculum:
                out.extend(self.path[k])
        if self.start == "attitude" and self.init_deg > 0:
            a, b = rng.random(2).tolist()
            d, at = self.init_deg, self.attitude
            out.append(("initial.attitude_deg", [at[0] + d * (2.0 * a - 1.0), at[1] + d * (2.0 * b - 1.0), at[2]]))
        elif self.start == "edge-angle" and self.init_deg > 0:
            out.append(("initial.pose[1]", self.edge_deg + (2.0 * rng.random() - 1.0) * self.init_deg))
        for path, rule in self.fields:
            kind = rule[0]
            if kind == "constant":
                value = rule[1]
            elif kind == "uniform":
                value = float(rng.uniform(rule[1], rule[2]))
            elif kind == "normal":
                # Truncated to the reach checked at construction: drawn again beyond it.
                value = float(rng.normal(rule[1], rule[2]))
                while abs(value - rule[1]) > NORMAL_REACH * rule[2]:
                    value = float(rng.normal(rule[1], rule[2]))
            else:
                value = rule[1][int(rng.integers(len(rule[1])))]
            out.append((path, value))
        seed = int(rng.integers(0, 2**63 - 1))
        return out, seed


#: The ``plant=`` names (the command line's) and the scene field's values they set.
PLANTS: Dict[str, str] = {"rapier": "Rapier", "rapier-rigid": "RapierRigid", "exact": "Exact", "paper": "Paper"}


def _with_plant(scene: Scene, plant: Optional[str]) -> Scene:
    if plant is None:
        return scene
    if plant not in PLANTS:
        raise ValueError(f"plant {plant!r}: expected one of {', '.join(PLANTS)}")
    return scene.with_values([("plant", PLANTS[plant])])


#: A curriculum's path ends where the baseline first comes this near its balance, deg.
PATH_END_DEG = 2.0


def _baseline_path(scene: Scene, task: str, steps: int) -> List[List[Tuple[str, Any]]]:
    """The ``initial`` fields of each control step of the baseline's own episode from the
    scene's start, up to where it first comes within ``PATH_END_DEG`` of the balance."""
    cubes = _cubli.Cubes(scene, 1, task)
    obs = np.zeros((1, cubes.observation_len), dtype=np.float32)
    cubes.reset([(0, [], 0)], obs)
    action = np.zeros((1, cubes.action_len), dtype=np.float32)
    reward, ended, active = np.zeros(1), np.zeros(1, dtype=bool), np.ones(1, dtype=bool)
    path = [cubes.restart_fields(0)]
    for _ in range(steps):
        cubes.baseline_actions(action)
        cubes.step(action, active, obs, reward, ended)
        if ended[0]:
            break
        path.append(cubes.restart_fields(0))
        if cubes.info(0)["balance_error_deg"] < PATH_END_DEG:
            break
    return path


#: The shaping terms a reward can add, by ``shaping``'s keys (each ``info["reward_KEY"]``).
SHAPING_TERMS = ("edge", "corner")


def _shaping(shaping: Optional[Dict[str, float]]) -> Dict[str, float]:
    """``shaping``'s weights, every term's (0 where not given), each checked."""
    weights = {k: 0.0 for k in SHAPING_TERMS}
    for key, w in (shaping or {}).items():
        if key not in weights:
            raise ValueError(f"shaping[{key!r}]: expected one of {', '.join(map(repr, SHAPING_TERMS))}")
        weights[key] = _args.real(f"shaping[{key!r}]", w)
        if not weights[key] >= 0.0:
            raise ValueError(f"shaping[{key!r}]={_args.shown(w)}: takes a weight at or above 0")
    return weights


def _cubes(
    task: str,
    scene,
    count: int,
    observe: str,
    randomize,
    init_deg,
    allow_large: bool = False,
    plant: Optional[str] = None,
    curriculum: float = 0.0,
    shaping: Optional[Dict[str, float]] = None,
) -> Tuple[Scene, _Draws, "_cubli.Cubes"]:
    """The task's scene, its reset draws and ``count`` cubes of it: what both env classes hold."""
    if task not in TASKS:
        raise ValueError(f"task {task!r}: expected one of {', '.join(TASKS)}")
    curriculum = _args.real("curriculum", curriculum)
    weights = _shaping(shaping)
    if not 0.0 <= curriculum <= 1.0:
        raise ValueError(f"curriculum={_args.shown(curriculum)}: takes a share of the resets, 0 to 1")
    if curriculum > 0.0 and task != "jump-up":
        raise ValueError(f"curriculum={curriculum}: only the jump-up has a path to start along (task {task!r})")
    t = TASKS[task]
    scene = _with_plant(_load(scene, t["scene"]), plant)
    cubes = _cubli.Cubes(
        scene, count, task, observe=observe, allow_large=allow_large, edge_bonus=weights["edge"], corner_bonus=weights["corner"]
    )
    draws = _Draws(task, scene, init_deg, randomize, cubes.check)
    if curriculum > 0.0:
        draws.follow(curriculum, _baseline_path(scene, task, 10 * round(1.0 / (scene.dt * scene.control_every))))
    return scene, draws, cubes


def _actions(action: Any, shape: Tuple[int, ...]) -> np.ndarray:
    """``action`` as a contiguous float32 array of ``shape``, or a ValueError that says what an
    action is."""
    what = "an action" if len(shape) == 1 else f"actions for {shape[0]} cubes"
    try:
        a = np.ascontiguousarray(action, dtype=np.float32)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected floats of shape {shape}, got {action!r} ({e})") from None
    if a.shape != shape:
        raise ValueError(f"{what}: expected shape {shape} (floats, [-1, 1] over the supply), got shape {a.shape}")
    return a


class _Form:
    """How an env hands out the engine's observations: less the balance (``relative``), then
    divided by each component's scale (``scaled``)."""

    def __init__(self, cubes: "_cubli.Cubes", relative: bool, scaled: bool):
        engine = cubes.equilibrium
        self.scale = _read_only(cubes.observation_scale if scaled else np.ones_like(engine))
        self.equilibrium = _read_only(engine / self.scale)
        self._offset = engine if relative else None
        self._scaled = scaled

    def apply(self, obs: np.ndarray, rows: Optional[List[int]] = None) -> None:
        """Turns the engine's observations in ``obs`` (all rows, or ``rows``) into the env's."""
        if rows is not None:
            part = obs[rows]
            self.apply(part)
            obs[rows] = part
            return
        if self._offset is not None:
            obs -= self._offset
        if self._scaled:
            np.divide(obs, self.scale, out=obs)


def _spaces(cubes: "_cubli.Cubes") -> Tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-np.inf, np.inf, shape=(cubes.observation_len,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(cubes.action_len,), dtype=np.float32)
    return obs, act


class CubliEnv(gym.Env):
    """One cube (see the module's documentation for observation, action, reward, termination,
    seeding and info).

    Args:
        task: ``"balance"``, ``"edge-balance"``, ``"jump-up"``, ``"fall"`` or ``"walk"``.
        scene: a :class:`cubli.Scene` or a scene file instead of the task's default.
        render_mode: ``"rgb_array"`` (uint8 pictures, ``width`` x ``height``) or ``"rerun"``
            (each episode to ``record_dir/episode-N.rrd`` and, with ``connect``, to a live
            viewer at that Rerun URL).
        observe: ``"measured"`` or ``"raw"``.
        randomize: ``{path: rule}`` over scene fields as sweeps name them; a rule is a
            value, ``("uniform", low, high)``, ``("normal", mean, sd)`` (truncated to
            mean +- ``NORMAL_REACH`` sd) or ``("choice", [values])``; every value a rule can
            draw (both ends of a range, each choice) is checked against the scene when the
            env is made. Fields the env draws itself (``seed``; the start while ``init_deg``
            is above 0) are refused.
        init_deg: the initial attitude's spread (default 5 deg for the corner, 3 deg for the
            edge, 0 for the jump-up).
        plant: ``"rapier"`` (the multibody), ``"rapier-rigid"`` (one Rapier body with rotors
            inside), ``"exact"`` or ``"paper"`` instead of the scene's own (exact in every
            default; on the floor with its own contacts).
        relative: give the observation less :attr:`equilibrium` (0 at the task's balance).
        scaled: divide each component by its scale (:attr:`observation_scale`); False gives
            the unscaled observation in rad, rad/s and m/s^2.
        curriculum: JumpUp only: the share of resets (0 to 1) that start part way up, in the
            true state of a control step drawn uniformly from the baseline's own jump (from
            the face to where it first comes within 2 deg of the corner); the others start
            on the face.
        shaping: ``{"edge": w, "corner": v}``: the weights of ``info["reward_edge"]`` and
            ``info["reward_corner"]`` added to the reward (0 where not given: unshaped).

    Attributes:
        equilibrium: the observation (float32, scaled as the env's) at the task's balance at
            rest; read-only (the relative observation is taken from it).
        observation_scale: each component's scale (float32, in the component's unit; ones
            with ``scaled=False``); read-only.
    """

    #: ``render_fps`` is the task's control rate, 1 / (dt control_every): 250 for every task but
    #: Walk-v0 (500); each instance's says its own.
    metadata = {"render_modes": ["rgb_array", "rerun"], "render_fps": 250}

    def __init__(
        self,
        task: str = "balance",
        scene: Union[None, Scene, str, "os.PathLike[str]"] = None,
        render_mode: Optional[str] = None,
        observe: str = "measured",
        randomize: Optional[Randomize] = None,
        init_deg: Optional[float] = None,
        width: int = 480,
        height: int = 360,
        record_dir: Union[str, "os.PathLike[str]"] = "runs",
        connect: Optional[str] = None,
        plant: Optional[str] = None,
        relative: bool = False,
        scaled: bool = True,
        curriculum: float = 0.0,
        shaping: Optional[Dict[str, float]] = None,
    ):
        if render_mode == "human":
            raise ValueError(HUMAN)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: expected one of {self.metadata['render_modes']}")
        self.scene, self._draws, self._cubes = _cubes(
            task, scene, 1, observe, randomize, init_deg, plant=plant, curriculum=curriculum, shaping=shaping
        )
        self._form = _Form(self._cubes, relative, scaled)
        self.equilibrium, self.observation_scale = self._form.equilibrium, self._form.scale
        self.observation_space, self.action_space = _spaces(self._cubes)
        self.render_mode = render_mode
        self.width, self.height = _args.whole("width", width, 1), _args.whole("height", height, 1)
        self.record_dir, self.connect = os.fspath(record_dir), connect
        self.metadata = dict(self.metadata, render_fps=round(1.0 / (self.scene.dt * self.scene.control_every)))
        self._obs = np.zeros((1, self._cubes.observation_len), dtype=np.float32)
        self._reward = np.zeros(1, dtype=np.float64)
        self._terminated = np.zeros(1, dtype=bool)
        self._active = np.ones(1, dtype=bool)
        self._episode = 0
        self._ready = False

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None):
        super().reset(seed=seed)
        fields, scene_seed = self._draws.draw(self.np_random)
        self._cubes.reset([(0, fields, scene_seed)], self._obs)
        self._form.apply(self._obs)
        self._ready = True
        if self.render_mode == "rerun":
            os.makedirs(self.record_dir, exist_ok=True)
            self._episode += 1
            path = os.path.join(self.record_dir, f"{self.scene.name}-episode-{self._episode}.rrd")
            self._cubes.record(0, path, self.connect)
        info = self._cubes.info(0)
        info["events"] = self._cubes.events(0)
        return self._obs[0].copy(), info

    def step(self, action):
        if not self._ready:
            raise gym.error.ResetNeeded("call reset before step")
        a = _actions(action, (self._cubes.action_len,)).reshape(1, -1)
        self._cubes.step(a, self._active, self._obs, self._reward, self._terminated)
        self._form.apply(self._obs)
        return self._obs[0].copy(), float(self._reward[0]), bool(self._terminated[0]), False, self._cubes.info(0)

    def render(self):
        if self.render_mode == "rgb_array":
            if not self._ready:
                raise gym.error.ResetNeeded("call reset before render")
            return self._cubes.render(0, self.width, self.height)
        return None

    def baseline_action(self) -> np.ndarray:
        """The action the scene's baseline controller (the LQR; the jump-up supervisor) would
        take now."""
        out = np.zeros((1, self._cubes.action_len), dtype=np.float32)
        self._cubes.baseline_actions(out)
        return out[0]

    def close(self):
        if self._ready:
            self._cubes.finish_recording(0)
        super().close()


class CubliVectorEnv(VectorEnv):
    """``num_envs`` cubes stepped in Rust, in parallel, with NumPy arrays in and out.

    Sub-environment i is seeded as Gymnasium's own vector environments do: ``reset(seed=s)``
    seeds it with ``s + i``, so it equals a single :class:`CubliEnv` reset with that seed, step
    for step. Autoreset is ``NEXT_STEP``: the step after an episode ends resets that cube (its
    action is ignored, its reward 0). With ``copy=False`` the returned arrays are the env's own
    buffers, overwritten by the next step (no copies at all). ``info`` holds the single env's
    numbers as arrays over the cubes (``disturbances_active`` as bit masks), each with its
    ``_key`` mask; ``with_info=False`` leaves it empty.

    Takes the arguments of :class:`CubliEnv` (but ``render_mode`` only ``"rgb_array"``, a
    picture of each cube; ``plant``, ``relative``, ``scaled``, ``curriculum`` and
    ``shaping`` alike, and it has
    ``equilibrium`` and ``observation_scale`` too) and
    ``max_episode_steps`` (default 1000). So many cubes that they
    would hold over 8 GB are refused (a ValueError with the estimate) unless
    ``allow_large=True``.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"], "render_fps": 250}

    def __init__(
        self,
        num_envs: int = 1,
        task: str = "balance",
        scene: Union[None, Scene, str, "os.PathLike[str]"] = None,
        max_episode_steps: Optional[int] = 1000,
        render_mode: Optional[str] = None,
        observe: str = "measured",
        randomize: Optional[Randomize] = None,
        init_deg: Optional[float] = None,
        width: int = 240,
        height: int = 180,
        copy: bool = True,
        with_info: bool = True,
        allow_large: bool = False,
        plant: Optional[str] = None,
        relative: bool = False,
        scaled: bool = True,
        curriculum: float = 0.0,
        shaping: Optional[Dict[str, float]] = None,
    ):
        num_envs = _args.whole("num_envs", num_envs, 1)
        if render_mode == "human":
            raise ValueError(HUMAN)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: the vector env draws rgb_array only")
        self.num_envs = int(num_envs)
        self.scene, self._draws, self._cubes = _cubes(
            task, scene, self.num_envs, observe, randomize, init_deg, allow_large, plant, curriculum, shaping
        )
        self._form = _Form(self._cubes, relative, scaled)
        self.equilibrium, self.observation_scale = self._form.equilibrium, self._form.scale
        self.single_observation_space, self.single_action_space = _spaces(self._cubes)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self.width, self.height = _args.whole("width", width, 1), _args.whole("height", height, 1)
        self.max_episode_steps = max_episode_steps
        self.metadata = dict(self.metadata, render_fps=round(1.0 / (self.scene.dt * self.scene.control_every)))
        self.copy = copy
        self.with_info = with_info
        n = self.num_envs
        self._obs = np.zeros((n, self._cubes.observation_len), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._steps = np.zeros(n, dtype=np.int64)
        self._autoreset = np.zeros(n, dtype=bool)
        self._rngs: List[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        self._ready = False

    def _out(self, *arrays):
        return tuple(a.copy() for a in arrays) if self.copy else arrays

    def reset(self, *, seed: Union[None, int, Sequence[Optional[int]]] = None, options: Optional[Dict[str, Any]] = None):
        super().reset(seed=seed)
        n = self.num_envs
        if seed is None:
            seeds: List[Optional[int]] = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"{len(seeds)} seeds for {n} environments")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        self._cubes.reset([(i, *self._draws.draw(self._rngs[i])) for i in range(n)], self._obs)
        self._form.apply(self._obs)
        self._steps[:] = 0
        self._autoreset[:] = False
        self._ready = True
        (obs,) = self._out(self._obs)
        return obs, self._infos()

    def step(self, actions):
        if not self._ready:
            raise gym.error.ResetNeeded("call reset before step")
        actions = _actions(actions, (self.num_envs, self._cubes.action_len))
        again = np.flatnonzero(self._autoreset)
        active = ~self._autoreset
        if again.size:
            self._cubes.reset([(int(i), *self._draws.draw(self._rngs[i])) for i in again], self._obs)
        self._cubes.step(actions, active, self._obs, self._rewards, self._terminated)
        self._form.apply(self._obs)
        if again.size:
            self._rewards[again] = 0.0
            self._terminated[again] = False
            self._steps[again] = 0
        self._steps[active] += 1
        if self.max_episode_steps is None:
            self._truncated[:] = False
        else:
            np.logical_and(self._steps >= self.max_episode_steps, ~self._terminated, out=self._truncated)
            self._truncated[again] = False
        np.logical_or(self._terminated, self._truncated, out=self._autoreset)
        obs, rewards, terminated, truncated = self._out(self._obs, self._rewards, self._terminated, self._truncated)
        return obs, rewards, terminated, truncated, self._infos()

    def reset_at(self, indices: Sequence[int], seeds: Optional[Sequence[Optional[int]]] = None) -> np.ndarray:
        """Resets the sub-envs ``indices`` now (each from its own generator, or reseeded with
        ``seeds``), so that their next step starts their new episode: the same-step reset of
        Stable-Baselines3's vector envs. Returns their first observations (a copy)."""
        idx = [int(i) for i in indices]
        if seeds is not None:
            if len(seeds) != len(idx):
                raise ValueError(f"{len(seeds)} seeds for {len(idx)} environments")
            for i, s in zip(idx, seeds):
                self._rngs[i] = seeding.np_random(s)[0]
        self._cubes.reset([(i, *self._draws.draw(self._rngs[i])) for i in idx], self._obs)
        self._form.apply(self._obs, idx)
        self._steps[idx] = 0
        self._autoreset[idx] = False
        self._terminated[idx] = False
        self._truncated[idx] = False
        return self._obs[idx].copy()

    def _infos(self) -> Dict[str, np.ndarray]:
        """The cubes' infos as arrays, each with its Gymnasium mask (every entry present)."""
        if not self.with_info:
            return {}
        infos = self._cubes.infos()
        everywhere = np.ones(self.num_envs, dtype=bool)
        for key in list(infos):
            infos["_" + key] = everywhere
        return infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._cubes.render(i, self.width, self.height) for i in range(self.num_envs))

    def baseline_actions(self) -> np.ndarray:
        """Each cube's baseline controller's action now (see :meth:`CubliEnv.baseline_action`)."""
        out = np.zeros((self.num_envs, self._cubes.action_len), dtype=np.float32)
        self._cubes.baseline_actions(out)
        return out

    def info(self, i: int) -> Dict[str, Any]:
        """Cube i's ``info`` as the single env gives it."""
        return self._cubes.info(i)


#: Why ``render_mode="human"`` is refused.
HUMAN = (
    "render_mode 'human': the env opens no window of its own; render_mode='rerun' streams the "
    "episodes to the Rerun viewer, 'rgb_array' gives frames, and gym.make(..., "
    "render_mode='human') shows those frames in Gymnasium's HumanRendering window (docs/python.md)"
)

#: Each environment's ``spec.reward_threshold``: a return its baseline controller clears (over
#: seeds 0 to 9 it returns 997.3 to 999.8 on Balance, 996.7 to 1000 on EdgeBalance, 727.0 on
#: JumpUp, 841.4 to 841.8 on Fall, 2440.1 on Walk; docs/python.md).
REWARD_THRESHOLDS = {
    "Balance-v0": 990.0,
    "EdgeBalance-v0": 990.0,
    "JumpUp-v0": 700.0,
    "Fall-v0": 800.0,
    "Walk-v0": 2400.0,
}


def _register() -> None:
    for name, task in (
        ("Balance-v0", "balance"),
        ("EdgeBalance-v0", "edge-balance"),
        ("JumpUp-v0", "jump-up"),
        ("Fall-v0", "fall"),
        ("Walk-v0", "walk"),
    ):
        env_id = f"cubli/{name}"
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="cubli.envs:CubliEnv",
            vector_entry_point="cubli.envs:CubliVectorEnv",
            # A walk of four steps takes about 8 s: 4000 steps of 2 ms.
            max_episode_steps=4000 if task == "walk" else 1000,
            reward_threshold=REWARD_THRESHOLDS[name],
            kwargs={"task": task},
        )


_register()
