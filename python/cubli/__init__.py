"""cubli: the simulator of a cube that balances on one corner with three reaction wheels.

The same validated physics, sensors, drivers and disturbances as the ``cubli`` command line,
as a Python package:

- :func:`load_scene` / :class:`Scene`: scenes read and set by the paths sweeps use;
- :func:`run`: one run, its summary (the fields of ``cubli run --json``) and its trajectory
  (NumPy arrays named like the CSV columns), with a built-in or a Python controller (volts,
  or a body torque the simulator allocates; :func:`volts_for_torque` is that allocation);
- :func:`sweep`: a sweep file's trials, as a dict of arrays or a pandas DataFrame;
- Gymnasium environments ``cubli/Balance-v0``, ``cubli/EdgeBalance-v0`` and
  ``cubli/JumpUp-v0`` (registered on import; see :mod:`cubli.envs`).

Errors carry the command line's message: bad input raises a ``ValueError`` subclass
(:class:`SceneError` naming the file, line and field; :class:`InputError` for an argument;
:class:`TooLargeError` for work beyond the machine, refused before it starts), a failed run a
``RuntimeError`` subclass (:class:`NonFiniteError`, :class:`LinkError` for a controller
outside the simulator, :class:`OutputError`, :class:`TrialsFailedError`).
"""

from ._cubli import (
    CSV_COLUMNS,
    OBSERVATION_FIELDS,
    STATE_FIELDS,
    InputError,
    LinkError,
    NonFiniteError,
    OutputError,
    Scene,
    SceneError,
    TooLargeError,
    TrialsFailedError,
    default_scene,
    load_scene,
)
from ._api import RunResult, run, sweep, volts_for_torque

from importlib.metadata import PackageNotFoundError, version as _version

try:
    #: The installed package's version (pyproject.toml's).
    __version__ = _version("cubli")
except PackageNotFoundError:  # a source tree on the path, not installed
    __version__ = "0+unknown"

from . import envs

__all__ = [
    "__version__",
    "CSV_COLUMNS",
    "InputError",
    "LinkError",
    "NonFiniteError",
    "OutputError",
    "SceneError",
    "TooLargeError",
    "TrialsFailedError",
    "OBSERVATION_FIELDS",
    "STATE_FIELDS",
    "RunResult",
    "Scene",
    "default_scene",
    "envs",
    "load_scene",
    "run",
    "sweep",
    "volts_for_torque",
]
