"""kestrel for Stable-Baselines3: ``SB3VecEnv``, a ``DroneVectorEnv`` as SB3's ``VecEnv``.

SB3 is not a dependency of kestrel; importing this module needs it
(``pip install stable-baselines3``)::

    from stable_baselines3 import PPO
    from kestrel.sb3 import SB3VecEnv

    env = SB3VecEnv(["scenes/train.ron"] * 2)
    PPO("MultiInputPolicy", env).learn(20_000)

The ``frame`` observation is a 120x160x1 uint8 image, so ``MultiInputPolicy`` gives it SB3's
CNN (NatureCNN) and the ``pose`` an MLP.
"""

from typing import Any, Optional, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from . import _INFO_KEYS, DroneVectorEnv, PathLike


class SB3VecEnv(VecEnv):
    """N kestrel drones on their own Rust threads, stepped together, as SB3's ``VecEnv``.

    Keywords go to ``DroneVectorEnv`` (``renderer``, ``stack``, ``fresh_layouts``,
    ``frame_layout``). SB3's conventions: an ended episode is reset in the same step, its
    last observation in ``infos[i]["terminal_observation"]`` and
    ``infos[i]["TimeLimit.truncated"]`` set when the scene's timeout ended it; rewards are
    float32. ``seed(s)`` makes the next ``reset`` start environment i with seed ``s + i``.
    """

    def __init__(self, scenes: Sequence[PathLike], **kwargs: Any):
        self.drones = DroneVectorEnv(scenes, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        super().__init__(len(scenes), self.drones.single_observation_space, self.drones.single_action_space)
        self._actions: Optional[np.ndarray] = None

    def reset(self):
        seeds = None if None in self._seeds else [int(s) for s in self._seeds]
        obs, infos = self.drones.reset(seed=seeds)
        self.reset_infos = [_info(infos, i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.drones.step(self._actions)
        dones = terminated | truncated
        out = []
        for i in range(self.num_envs):
            if dones[i]:
                info = _info(infos["final_info"], i)
                info["terminal_observation"] = infos["final_obs"][i]
                self.reset_infos[i] = _info(infos, i)
            else:
                info = _info(infos, i)
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            out.append(info)
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.drones.close()

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self.drones, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.drones, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        method = getattr(self.drones, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list:
        return [False for _ in self._get_indices(indices)]


def _info(infos: dict, i: int) -> dict:
    """Environment i's own ``info`` from Gymnasium's batched form."""
    return {key: infos[key][i] for key in _INFO_KEYS}
