"""Type stubs of the extension module (see cubli/__init__.py for the documented API)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

CSV_COLUMNS: List[str]
"""The trajectory's columns, as the binary's CSV names them."""
STATE_FIELDS: List[str]
"""The layout of the state a Python controller is given."""
OBSERVATION_LEN: int
OBSERVATION_FIELDS: Dict[str, List[str]]
"""The names of each observation's components, in order, by ``observe``."""
TASKS: Dict[str, Dict[str, Any]]
"""Each environment task's settings."""

class SceneError(ValueError): ...
class InputError(ValueError): ...
class TooLargeError(ValueError): ...
class OutputError(RuntimeError): ...
class NonFiniteError(RuntimeError): ...
class LinkError(RuntimeError): ...
class TrialsFailedError(RuntimeError): ...

class Scene:
    """A validated scene; its fields are read and set by the paths sweeps use
    (``"true_params.m"``, ``"initial.attitude_deg[0]"``, ``"disturbances[0].force.magnitude"``)."""

    @staticmethod
    def from_text(text: str, source: str = "<text>") -> Scene: ...
    def get(self, path: str) -> Any:
        """The field's value (a number, a list, a dict for a structure). Raises ValueError."""
    def set(self, path: str, value: Union[float, Sequence[float]]) -> None:
        """Sets the field and validates the scene; raises ValueError with file, line and
        field, and leaves the scene unchanged."""
    def with_values(self, values: Sequence[Tuple[str, Union[float, Sequence[float]]]]) -> Scene: ...
    def to_ron(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def dt(self) -> float:
        """Physics step, s."""
    @property
    def duration(self) -> float:
        """s"""
    @property
    def control_every(self) -> int: ...
    @property
    def v_max(self) -> float:
        """Supply limit of the true model, V."""
    @property
    def plant(self) -> str: ...
    @property
    def controller(self) -> str: ...
    @property
    def warnings(self) -> List[str]: ...

def load_scene(path: Union[str, PathLike[str]]) -> Scene: ...
def default_scene(name: str) -> Scene:
    """``"balance"``, ``"edge-balance"``, ``"jump-up"`` or ``"paper-balance"``."""

def run(
    scene: Scene,
    controller: Union[None, str, Callable[[np.ndarray], Sequence[float]]],
    plant: Optional[str],
    duration: Optional[float],
    pushes: Sequence[Tuple[float, float, float, float]],
    record: Optional[str],
    csv: Optional[str],
    allow_large: bool = False,
    output: str = "volts",
    overrides: List[Tuple[str, str]] = ...,
    input: str = "state",
    signals: List[Tuple[str, str]] = ...,
) -> Tuple[str, Dict[str, npt.NDArray[np.float64]]]: ...
def volts_for_torque(scene: Scene, torque: List[float], wheel_speeds: List[float]) -> List[float]: ...
def main(argv: List[str]) -> int: ...
def sweep(
    path: str, jobs: Optional[int] = None, out: Optional[str] = None, allow_large: bool = False
) -> str: ...

class Cubes:
    """N cubes of one task, stepped together (the environments' engine)."""

    def __init__(
        self,
        scene: Scene,
        count: int,
        task: str,
        observe: str = "measured",
        allow_large: bool = False,
        edge_bonus: float = 0.0,
        corner_bonus: float = 0.0,
    ) -> None: ...
    def restart_fields(self, i: int) -> List[Tuple[str, Any]]: ...
    @property
    def observation_len(self) -> int: ...
    @property
    def equilibrium(self) -> npt.NDArray[np.float32]: ...
    @property
    def observation_scale(self) -> npt.NDArray[np.float32]: ...
    @property
    def action_len(self) -> int: ...
    def check(self, fields: Sequence[Tuple[str, Any]]) -> None: ...
    def reset(
        self,
        items: Sequence[Tuple[int, Sequence[Tuple[str, Any]], int]],
        obs: npt.NDArray[np.float32],
    ) -> None: ...
    def step(
        self,
        actions: npt.NDArray[np.float32],
        active: npt.NDArray[np.bool_],
        obs: npt.NDArray[np.float32],
        rewards: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
    ) -> None: ...
    def info(self, i: int) -> Dict[str, Any]: ...
    def events(self, i: int) -> List[Tuple[float, float, str]]: ...
    def baseline_actions(self, out: npt.NDArray[np.float32]) -> None: ...
    def render(self, i: int, width: int, height: int) -> npt.NDArray[np.uint8]: ...
    def record(self, i: int, path: Union[str, PathLike[str]], connect: Optional[str] = None) -> None: ...
    def finish_recording(self, i: int) -> Optional[str]: ...
    def scene(self, i: int) -> Scene: ...
