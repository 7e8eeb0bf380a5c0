"""Stable-Baselines3 on the native vector env: :class:`VecEnv` is an SB3 ``VecEnv`` over
:class:`cubli.envs.CubliVectorEnv`, with SB3's semantics: a sub-env that ends is reset in the
same step, its last observation in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` set where the time limit ended it.

    from stable_baselines3 import PPO
    from cubli.sb3 import VecEnv

    env = VecEnv("cubli/Balance-v0", n_envs=8, seed=0)
    model = PPO("MlpPolicy", env, verbose=1).learn(100_000)

``pip install "./python[sb3]"`` installs Stable-Baselines3 (and torch) with the package.
"""

from typing import Any, List, Optional, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv as _VecEnv

from .envs import CubliVectorEnv


class VecEnv(_VecEnv):
    """``n_envs`` cubes of the registered environment ``env_id`` (``"cubli/Balance-v0"`` ...)
    stepped together in Rust; ``seed`` seeds sub-env i with ``seed + i`` (as the native vector
    env does); other keyword arguments go to :class:`cubli.envs.CubliVectorEnv` (``observe``,
    ``randomize``, ``init_deg``, ``plant``, ``relative``, ``scaled``, ``curriculum``,
    ``shaping``). The episode's time limit is the registered ``max_episode_steps``."""

    def __init__(self, env_id: str, n_envs: int = 1, seed: Optional[int] = None, **kwargs: Any):
        spec = gym.spec(env_id)
        options = dict(spec.kwargs, **kwargs)
        options.setdefault("max_episode_steps", spec.max_episode_steps)
        self.venv = CubliVectorEnv(num_envs=n_envs, copy=True, with_info=False, **options)
        super().__init__(n_envs, self.venv.single_observation_space, self.venv.single_action_space)
        self.spec = spec
        self._seed = seed
        self._actions: Optional[np.ndarray] = None

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        seed = seeds[0] if seeds and seeds[0] is not None else self._seed
        obs, _ = self.venv.reset(seed=seed)
        self._seed = None
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32)

    def step_wait(self):
        obs, rewards, terminated, truncated, _ = self.venv.step(self._actions)
        dones = terminated | truncated
        infos: List[dict] = [{} for _ in range(self.num_envs)]
        ended = np.flatnonzero(dones)
        for i in ended:
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if ended.size:
            obs[ended] = self.venv.reset_at(ended)
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices=None) -> List[Any]:
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> List[Any]:
        if method_name == "baseline_action":
            actions = self.venv.baseline_actions()
            return [actions[i] for i in self._get_indices(indices)]
        if method_name == "info":
            return [self.venv.info(i) for i in self._get_indices(indices)]
        raise AttributeError(f"{method_name}: the sub-envs offer baseline_action and info")

    def env_is_wrapped(self, wrapper_class, indices=None) -> List[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def baseline_actions(self) -> np.ndarray:
        """Each cube's baseline controller's action now."""
        return self.venv.baseline_actions()
