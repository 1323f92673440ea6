"""kestrel from Python: the drone obstacle-avoidance simulator as a Gymnasium environment.

- ``DroneEnv(scene=..., renderer="cpu", seed=...)``: one drone, one 15 Hz decision per step;
  also ``gymnasium.make("kestrel/Drone-v0", scene=...)``.
- ``DroneVectorEnv(scenes, ...)``: N environments stepped together on N Rust threads.
- ``policy("expert")``: a kestrel policy (scripted or learned) that acts in an environment.
- ``read_dataset(path)``: a recorded session as numpy arrays.
- ``trial(scene, policy, seed)``: one Rust trial, for comparison; ``summary(results)``: the
  Rust report's tables.

The simulation, the camera and the policies are the Rust crate's own code (``kestrel._native``);
an episode here flies exactly the trajectory a Rust trial flies for the same seed and commands.
"""

from __future__ import annotations

import json
import operator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from ._native import DatasetFileError, SceneFileError

__all__ = [
    "ACTIONS",
    "COLLISION_PENALTY",
    "DatasetFileError",
    "DroneEnv",
    "DroneVectorEnv",
    "Policy",
    "Recording",
    "SceneFileError",
    "dagger",
    "policies",
    "policy",
    "read_dataset",
    "summary",
    "trial",
]

#: Action index -> command name (the dataset's label order).
ACTIONS = tuple(_native.ACTIONS)
#: Reward lost on a collision or on leaving the corridor, on top of the progress reward.
COLLISION_PENALTY = float(_native.COLLISION_PENALTY)
#: Camera image height and width, pixels, and frames per clip (one second at 15 Hz).
HEIGHT, WIDTH, HISTORY = _native.HEIGHT, _native.WIDTH, _native.HISTORY

PathLike = Union[str, Path]

#: The axis orders of the ``frame`` observation (``frame_layout``), for one frame and, with
#: ``stack=True``, for the last 15: ``"hwc"`` is 120x160x1 (120x160x15), the channels-last
#: uint8 image SB3's ``CnnPolicy`` and CleanRL's Atari agents take; ``"chw"`` is 1x120x160
#: (15x120x160), channels first as PyTorch's convolutions take; ``"hw"`` is the plain
#: 120x160 image (15x120x160 stacked), the shapes before the channel axis came.
FRAME_LAYOUTS = ("hwc", "chw", "hw")


def _frame_shape(layout: str, stack: bool) -> tuple:
    if layout not in FRAME_LAYOUTS:
        raise ValueError(f"frame_layout must be one of {', '.join(FRAME_LAYOUTS)}, not {layout!r}")
    channels = HISTORY if stack else 1
    if layout == "hwc":
        return (HEIGHT, WIDTH, channels)
    if layout == "hw" and not stack:
        return (HEIGHT, WIDTH)
    return (channels, HEIGHT, WIDTH)


def _arrange(frames: bytes, layout: str) -> np.ndarray:
    """A frame (or a stack, oldest first) in ``layout``'s axis order; a view, not a copy."""
    chw = np.frombuffer(frames, dtype=np.uint8).reshape(-1, HEIGHT, WIDTH)
    if layout == "hwc":
        return chw.transpose(1, 2, 0)
    return chw[0] if layout == "hw" and len(chw) == 1 else chw


def _observation_space(scene: dict, camera: bool, stack: bool, layout: str) -> spaces.Dict:
    # The drone cannot fly farther than its speed allows before the timeout.
    reach = scene["speed"] * scene["timeout_s"]
    half = scene["width"] / 2
    pose = spaces.Box(
        np.array([-reach, -half, -np.pi], dtype=np.float32),
        np.array([scene["length"] + reach, half, np.pi], dtype=np.float32),
        dtype=np.float32,
    )
    shape = _frame_shape(layout, stack)
    if not camera:
        return spaces.Dict({"pose": pose})
    frame = spaces.Box(0, 255, shape=shape, dtype=np.uint8)
    return spaces.Dict({"frame": frame, "pose": pose})


#: What ``info`` holds, per step: the outcome, then numbers.
_INFO_KEYS = tuple(_native.INFO_KEYS)


def _info(tick: dict) -> dict:
    return {key: tick[key] for key in _INFO_KEYS}


class _Native:
    """Observation building shared by the single and the vector environment."""

    _envs: Any
    _camera: bool
    _stack: bool
    _layout: str

    def _frame(self, tick: dict, i: int) -> np.ndarray:
        return _arrange(self._envs.frame_stack(i) if self._stack else tick["frame"], self._layout)

    def _observation(self, tick: dict, i: int) -> dict:
        obs = {"pose": np.array([tick["x"], tick["z"], tick["heading"]], dtype=np.float32)}
        if self._camera:
            obs["frame"] = self._frame(tick, i)
        return obs


class DroneEnv(_Native, gym.Env):
    """One drone flying one map, one step per 15 Hz decision.

    ## Action Space
    ``Discrete(3)``: 0 = left, 1 = straight, 2 = right (``ACTIONS``), each an incremental
    heading change held until the next step (1/15 s of simulated time).

    ## Observation Space
    A dict: ``"frame"``, the uint8 camera image, 120x160x1 (with ``stack=True`` the last 15,
    oldest first, 120x160x15, padded with the oldest early on; other axis orders by
    ``frame_layout``, see ``FRAME_LAYOUTS``; absent with ``renderer=None``), and ``"pose"``,
    float32 ``[x, z, heading]`` in metres and radians (x along the map towards the goal,
    heading 0 facing the goal, positive to the left).

    ## Rewards
    The progress along x since the previous step, metres, minus ``COLLISION_PENALTY`` (10)
    on a collision or on leaving the corridor. Flying the whole map earns about its length.

    ## Starting State
    ``reset(seed=s)`` starts the episode a Rust trial with seed ``s`` flies: the same start
    jitter and, on a generator scene with ``fresh_layouts=True``, the layout ``record`` draws
    for seed ``s`` (``fresh_layouts=False`` keeps the file's layout, as trials do).

    ## Episode End
    ``terminated`` on a collision (within 0.05 m of an obstacle or wall), on leaving the
    corridor (behind the back ends of the side walls, or outside them: rounding a wall's end
    is no way to the goal) or on crossing the goal line; ``truncated`` when the scene's
    timeout runs out.

    ## Info
    ``outcome`` (``None`` while flying, then ``"success"``, ``"collision"``,
    ``"out_of_bounds"`` or ``"timeout"``), ``time_s``, ``clearance`` (metres between the body
    and the nearest surface now), ``min_clearance`` and ``farthest_x`` (the thesis's farthest
    point, metres).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(
        self,
        scene: PathLike,
        renderer: Optional[str] = "cpu",
        seed: Optional[int] = None,
        stack: bool = False,
        fresh_layouts: bool = True,
        render_mode: Optional[str] = None,
        frame_layout: str = "hwc",
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        if render_mode is not None and renderer is None:
            raise ValueError("render_mode='rgb_array' needs a camera: renderer='cpu'")
        self._envs = _native.Envs([str(scene)], renderer, fresh_layouts)
        self._camera = renderer is not None
        self._stack = stack
        self._layout = frame_layout
        self._seed = seed
        self._tick: Optional[dict] = None
        self.render_mode = render_mode
        self.scene = self._envs.scene(0)
        self.action_space = spaces.Discrete(3)
        self.observation_space = _observation_space(self.scene, self._camera, stack, frame_layout)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is None and self._seed is not None:
            seed, self._seed = self._seed, None
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(2**63))
        self._tick = self._envs.reset_one(0, episode_seed)
        return self._observation(self._tick, 0), _info(self._tick)

    def step(self, action):
        try:
            a = operator.index(action)
        except TypeError:
            a = int(action) if self.action_space.contains(action) else -1
        if not 0 <= a < 3:
            raise ValueError(f"action must be 0 (left), 1 (straight) or 2 (right), not {action!r}")
        ((tick, reward, terminated, truncated),) = self._envs.step([a])
        self._tick = tick
        return self._observation(tick, 0), float(reward), terminated, truncated, _info(tick)

    def render(self):
        if self.render_mode != "rgb_array" or self._tick is None:
            return None
        gray = np.frombuffer(self._tick["frame"], dtype=np.uint8).reshape(HEIGHT, WIDTH)
        return np.repeat(gray[:, :, None], 3, axis=2)


class DroneVectorEnv(_Native, VectorEnv):
    """N drones, each on its own map and simulation thread, stepped together.

    After handing over its step, each simulation thread waits awake for the next ``step``
    (yielding to other threads) for up to 400 µs before it sleeps: a fast step loop never
    pays for waking it, and a slow one costs each thread at most that much CPU per step.

    Spaces, rewards and infos are ``DroneEnv``'s, batched. An environment whose episode ended
    starts its next one with a seed drawn from the vector environment's generator, as
    ``autoreset_mode`` says (Gymnasium's two modes):

    - ``"NextStep"`` (the default): the next ``step`` resets it, and its action in that step
      is ignored;
    - ``"SameStep"``: the ``step`` that ends it resets it at once and returns the new
      episode's first observation; the last observation of the ended one is in
      ``infos["final_obs"][i]`` and its info in ``infos["final_info"]`` (masks
      ``infos["_final_obs"]``, ``infos["_final_info"]``). Stable-Baselines3's vector
      environments work this way (``kestrel.sb3.SB3VecEnv``).
    """

    def __init__(
        self,
        scenes: Sequence[PathLike],
        renderer: Optional[str] = "cpu",
        stack: bool = False,
        fresh_layouts: bool = True,
        frame_layout: str = "hwc",
        autoreset_mode: Union[str, AutoresetMode] = AutoresetMode.NEXT_STEP,
    ):
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NextStep or SameStep, not {mode.value}")
        self.metadata = {"autoreset_mode": mode}
        self._envs = _native.Envs([str(s) for s in scenes], renderer, fresh_layouts)
        self._camera = renderer is not None
        self._stack = stack
        self._layout = frame_layout
        self.num_envs = len(scenes)
        self.single_action_space = spaces.Discrete(3)
        self.scenes = [self._envs.scene(i) for i in range(self.num_envs)]
        # One space for all: the widest map's bounds.
        widest = {k: max(s[k] for s in self.scenes) for k in ("speed", "timeout_s", "width", "length")}
        self.single_observation_space = _observation_space(widest, self._camera, stack, frame_layout)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._same_step = mode == AutoresetMode.SAME_STEP
        self._frames_shape = (self.num_envs, *self.single_observation_space["frame"].shape) if self._camera else None

    def _batch(self, frames: Optional[np.ndarray], pose: np.ndarray, infos: dict):
        """Observations and infos of every environment from one native batch of ticks
        (``Envs.ticks``): frames (n x 120 x 160), poses and infos, already batched."""
        obs = {"pose": pose}
        if self._camera:
            if self._stack:
                obs["frame"] = np.stack([_arrange(self._envs.frame_stack(i), self._layout) for i in range(self.num_envs)])
            else:
                obs["frame"] = frames.reshape(self._frames_shape)
        return obs, infos

    def _draw_seed(self) -> int:
        return int(self.np_random.integers(2**63))

    def reset(self, *, seed: Union[int, Sequence[int], None] = None, options: Optional[dict] = None):
        if isinstance(seed, int):
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)
            seeds = [seed + i for i in range(self.num_envs)]
        elif seed is not None:
            seeds = [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments")
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seeds[0])
        else:
            seeds = [self._draw_seed() for _ in range(self.num_envs)]
        self._ended = np.zeros(self.num_envs, dtype=bool)
        return self._batch(*self._envs.reset(seeds))

    def step(self, actions):
        flying = np.asarray(actions).tolist()
        # An ended environment starts its next episode in the native step, beside the others.
        seeds = [self._draw_seed() if ended else None for ended in self._ended] if self._ended.any() else None
        ticks, rewards, terminated, truncated = self._envs.step_batch(flying, seeds)
        ended = terminated | truncated
        if self._same_step and ended.any():
            final_obs, final_info = self._batch(*ticks)
            last = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(ended):
                last[i] = {key: value[i] for key, value in final_obs.items()}
                self._envs.reset_one(i, self._draw_seed())
            final = {"final_obs": last, "_final_obs": ended, "final_info": _masked(final_info, ended)}
            final["_final_info"] = ended.copy()
            obs, infos = self._batch(*self._envs.ticks())
            infos.update(final)
        else:
            self._ended = ended
            obs, infos = self._batch(*ticks)
        return obs, rewards, terminated, truncated, infos


def _masked(infos: dict, present: np.ndarray) -> dict:
    """Batched ``infos`` for the environments ``present`` alone: the others' entries blank
    (None or 0) and masked off."""
    out = {}
    for key, value in infos.items():
        if key.startswith("_"):
            out[key] = present.copy()
        else:
            blank = np.where(present, value, None if value.dtype == object else 0)
            out[key] = blank.astype(value.dtype)
    return out


class Policy:
    """A kestrel policy (``expert``, ``teacher``, ``straight``, ``3dcnn:RUN``, ...).

    ``act(env)`` returns the action it chooses for the environment's current observation: the
    same observation a Rust trial gives it, privileged geometry included for the scripted
    experts. It keeps state between decisions (the teacher's memory, a network's frame
    stream), so use one instance per environment, ask it once per step, and ``reset()`` it
    when its environment resets.
    """

    def __init__(self, spec: str):
        self._native = _native.Policy(spec)

    @property
    def spec(self) -> str:
        return self._native.spec

    def act(self, env: Union[DroneEnv, DroneVectorEnv], index: int = 0) -> int:
        native = env.unwrapped if isinstance(env, gym.Env) else env
        return native._envs.ask(index, self._native)

    def reset(self) -> None:
        self._native.reset()

    def __repr__(self) -> str:
        return f"kestrel.Policy({self.spec!r})"


# `gymnasium.make("kestrel/Drone-v0", scene=...)` builds a DroneEnv (with Gymnasium's wrappers).
gym.register(id="kestrel/Drone-v0", entry_point="kestrel:DroneEnv")


def policy(spec: str) -> Policy:
    """The registered policy ``spec`` names (``NAME`` or ``NAME:ARG``, as ``--policy`` takes)."""
    return Policy(spec)


def policies() -> dict:
    """Every registered policy name with its description."""
    return dict(_native.policies())


def trial(scene: PathLike, policy: str, seed: int, renderer: Optional[str] = "cpu") -> dict:
    """One Rust trial (the ``trials`` binary's code): outcome, farthest_x, time_s, min_clearance."""
    return _native.trial(str(scene), policy, seed, renderer)


def summary(results: Sequence[tuple]) -> str:
    """The Rust report's tables (thesis Tables 7 and 8, as in summary.md) for finished
    episodes, each ``(policy, map, outcome, farthest_x)``."""
    return _native.summary([(str(p), str(m), str(o), float(f)) for p, m, o, f in results])


@dataclass
class Recording:
    """A recorded session, one row per frame over all readable episodes in recording order."""

    frames: np.ndarray  #: (N, 120, 160) uint8 gray levels
    labels: np.ndarray  #: (N,) int64, the pilot's command (0 left, 1 straight, 2 right)
    executed: np.ndarray  #: (N,) int64, the command flown (differs during perturbations)
    episode: np.ndarray  #: (N,) int64, index into ``episodes``
    t: np.ndarray  #: (N,) float64 seconds since the episode began
    x: np.ndarray  #: (N,) float32 metres along the map
    z: np.ndarray  #: (N,) float32 metres across the map
    heading: np.ndarray  #: (N,) float32 radians
    aim: np.ndarray  #: (N,) float32 radians, where the pilot steered relative to the heading (the teacher's plan); NaN where it gave none or in sessions before format 3
    flown_by: list  #: per frame: "pilot", "perturbation", "student", "takeover" or None
    takeover: np.ndarray  #: (N,) bool: the pilot had taken over from a student (False in old sessions)
    trainable: np.ndarray  #: (N,) bool: ``labels`` is the pilot's; False for the frames a person only watched (human-gated sessions)
    episodes: list  #: episode folder names
    complete: np.ndarray  #: (episodes,) bool: the episode ended cleanly
    problems: list  #: one message per episode that could not be read
    scene: str
    pilot: str
    renderer: str

    def __len__(self) -> int:
        return len(self.labels)


def dagger(out: PathLike, **flags) -> dict:
    """Runs (or resumes) a DAgger run in ``out`` as the ``dagger`` command does, in this
    process, and returns its ``chosen.json``: the round kept on the validation suite.

    Each keyword is one of the command's flags, ``_`` for ``-``: ``model="cnn"``,
    ``rounds=2``, ``minutes=0.5``, ``validation="scenes/validation.ron:20"``,
    ``resume=True``; a list gives a flag several values (``map=[...]``). Bad flags raise
    ``ValueError`` with the command's message; a failing run raises ``RuntimeError``.
    """
    _native.dagger(str(out), **{k: str(v) if isinstance(v, Path) else v for k, v in flags.items()})
    with open(Path(out) / "chosen.json") as f:
        return json.load(f)


def read_dataset(path: PathLike) -> Recording:
    """Reads a session folder written by ``record`` (DATASET.md) as numpy arrays."""
    raw = _native.read_dataset(str(path))
    eps = raw["episodes"]

    def cat(key, dtype):
        parts = [np.asarray(e[key], dtype=dtype) for e in eps]
        return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

    frames = [np.frombuffer(e["frames"], dtype=np.uint8).reshape(-1, HEIGHT, WIDTH) for e in eps]
    return Recording(
        frames=np.concatenate(frames) if frames else np.zeros((0, HEIGHT, WIDTH), np.uint8),
        labels=cat("label", np.int64),
        executed=cat("executed", np.int64),
        episode=np.concatenate([np.full(len(e["label"]), i) for i, e in enumerate(eps)])
        if eps
        else np.zeros(0, np.int64),
        t=cat("t", np.float64),
        x=cat("x", np.float32),
        z=cat("z", np.float32),
        heading=cat("heading", np.float32),
        aim=cat("aim", np.float32),
        flown_by=[f for e in eps for f in e["flown_by"]],
        takeover=np.array([f == "takeover" for e in eps for f in e["flown_by"]], dtype=bool),
        trainable=cat("trainable", bool),
        episodes=[e["name"] for e in eps],
        complete=np.array([e["complete"] for e in eps], dtype=bool),
        problems=list(raw["problems"]),
        scene=raw["scene"],
        pilot=raw["pilot"],
        renderer=raw["renderer"],
    )
