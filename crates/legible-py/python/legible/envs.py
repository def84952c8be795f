"""Gymnasium environments stepped in Rust (crate glmm-sim), bit for bit the Rust environment's.

- :class:`TwoBlock`: the GLMM two-block pick (a Panda on a table, two to five cubes,
  OSC_POSITION-like control at 20 Hz, success = a cube lifted 4 cm), a ``gymnasium.Env``.
- :class:`TwoBlockVectorEnv`: ``num_envs`` of them stepped together in Rust on a thread pool
  with the GIL released, a ``gymnasium.vector.VectorEnv`` with NEXT_STEP autoreset.
- :class:`ButtonPress`: Busch et al.'s button scene (a red and a yellow button a hand-width
  apart; press the target), kinematic, a ``gymnasium.Env`` (``"legible/ButtonPress-v0"``).
- :class:`ButtonScene`: the same scene, episodic, as the Busch experiments use it: play a joint
  trajectory and find the press, or IK a TCP path into joints.

The two-block classes are registered as ``"legible/TwoBlock-v0"`` when this module is imported (``import
legible`` does), so ``gymnasium.make("legible/TwoBlock-v0", n_cubes=3)`` and
``gymnasium.make_vec("legible/TwoBlock-v0", num_envs=16)`` work.

Observations are dicts keyed by robosuite's names, as the workspace's HDF5 datasets use them:
``robot0_eef_pos`` (3), ``robot0_eef_quat`` (4, xyzw), ``robot0_gripper_qpos`` (2), then per
cube letter L = A..E (A red, B green, C blue, D yellow, E purple) ``cube{L}_pos`` (3),
``cube{L}_quat`` (4), ``gripper_to_cube{L}`` (3, eef minus cube). With ``flat=True`` they are
one array of ``9 + 10 * n_cubes`` values in that order (the Rust layout, not Gymnasium's sorted
flatten).

Bad arguments raise :class:`legible.LegibleError` (a ``ValueError``) with the Rust message; a
URDF file that does not exist raises ``FileNotFoundError``.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from legible import _native
from legible._native import autoreset_seeds, button_press_config, obs_layout, two_block_config

__all__ = [
    "ButtonPress",
    "ButtonScene",
    "TwoBlock",
    "TwoBlockVectorEnv",
    "autoreset_seeds",
    "button_press_config",
    "make_overlay",
    "obs_layout",
    "two_block_config",
]

#: The Gymnasium id both two-block classes are registered under.
TWO_BLOCK_ID = "legible/TwoBlock-v0"
#: The Gymnasium id of :class:`ButtonPress`.
BUTTON_PRESS_ID = "legible/ButtonPress-v0"

_GRASP_RULES = ("between_pads", "proximity")
_TABLE_CONTACT = ("ignore", "report", "end_episode")


def _merge(base: Dict[str, Any], overlay: Mapping[str, Any]) -> Dict[str, Any]:
    """Deep merge of two JSON objects (the overlay wins; objects merge key by key)."""
    out = dict(base)
    for k, v in overlay.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def make_overlay(
    *,
    robot_urdf: Optional[Union[str, os.PathLike]] = None,
    urdf_options: Optional[Mapping[str, Any]] = None,
    robot_links: Optional[Mapping[str, Any]] = None,
    grasp_rule: Optional[str] = None,
    grasp: Optional[Mapping[str, Any]] = None,
    table_contact: Optional[str] = None,
    table_contact_tolerance: Optional[float] = None,
    horizon: Optional[int] = None,
    placement_noise: Optional[float] = None,
    joint_noise: Optional[float] = None,
    yaw_noise: Optional[float] = None,
    config: Optional[Mapping[str, Any]] = None,
) -> Optional[str]:
    """The JSON overlay of :class:`TwoBlock`'s keyword arguments (``None`` when there is none).

    ``config`` (a raw ``TwoBlockConfig`` overlay, as in a demos file's ``env_kwargs``) comes
    first; the named keyword arguments are merged over it. Rust checks every key and value.
    """
    o: Dict[str, Any] = dict(config or {})
    if not isinstance(config, (Mapping, type(None))):
        raise _native.LegibleError(f"`config` must be a dict, got {config!r}")
    named: Dict[str, Any] = {}
    if robot_urdf is not None or urdf_options is not None:
        if robot_urdf is None:
            raise _native.LegibleError("`urdf_options` needs `robot_urdf`")
        named.setdefault("robot", {})["description"] = {
            "urdf": {"path": os.fspath(robot_urdf), "options": dict(urdf_options or {})}
        }
    if robot_links is not None:
        named.setdefault("robot", {}).update(dict(robot_links))
    if grasp is not None:
        named["grasp"] = dict(grasp)
    if grasp_rule is not None:
        if grasp_rule not in _GRASP_RULES:
            raise _native.LegibleError(
                f"invalid `grasp_rule` = {grasp_rule!r}: one of {', '.join(_GRASP_RULES)}"
            )
        named.setdefault("grasp", {})["rule"] = grasp_rule
    if table_contact is not None:
        if table_contact not in _TABLE_CONTACT:
            raise _native.LegibleError(
                f"invalid `table_contact` = {table_contact!r}: one of {', '.join(_TABLE_CONTACT)}"
            )
        named.setdefault("table_contact", {})["mode"] = table_contact
    if table_contact_tolerance is not None:
        named.setdefault("table_contact", {})["tolerance"] = table_contact_tolerance
    for key, value in (
        ("horizon", horizon),
        ("placement_noise", placement_noise),
        ("joint_noise", joint_noise),
        ("yaw_noise", yaw_noise),
    ):
        if value is not None:
            named[key] = value
    for key, value in list(named.items()) + list(named.get("table_contact", {}).items()):
        if isinstance(value, float) and not math.isfinite(value):
            name = "table_contact_tolerance" if key == "tolerance" else key
            raise _native.LegibleError(f"invalid `{name}` = {value}: must be finite")
    o = _merge(o, named)
    if not o:
        return None
    try:
        return json.dumps(o, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise _native.LegibleError(f"invalid config overlay: {e}") from None


def _spaces(
    layout: Sequence[Tuple[str, int, int]], gripper_range: Tuple[float, float], dtype: Any
) -> Tuple[spaces.Dict, spaces.Box]:
    """The dict and flat observation spaces: quaternions in [-1, 1], the finger coordinates in
    the gripper's range (``[q, -q]``), everything else unbounded."""
    lo_f, hi_f = gripper_range
    parts: Dict[str, spaces.Box] = {}
    lows: List[np.ndarray] = []
    highs: List[np.ndarray] = []
    for key, a, b in layout:
        n = b - a
        if key.endswith("_quat"):
            low, high = np.full(n, -1.0), np.full(n, 1.0)
        elif key == "robot0_gripper_qpos":
            low, high = np.array([lo_f, -hi_f]), np.array([hi_f, -lo_f])
        else:
            low, high = np.full(n, -np.inf), np.full(n, np.inf)
        parts[key] = spaces.Box(low.astype(dtype), high.astype(dtype), (n,), dtype)
        lows.append(low)
        highs.append(high)
    flat = spaces.Box(
        np.concatenate(lows).astype(dtype), np.concatenate(highs).astype(dtype), dtype=dtype
    )
    return spaces.Dict(parts), flat


def _no_render(render_mode: Optional[str]) -> None:
    """These environments draw nothing: ``render_mode`` must be ``None``."""
    if render_mode is not None:
        raise _native.LegibleError(
            f"invalid `render_mode` = {render_mode!r}: this environment does not render"
        )


def _obs_dtype(obs_dtype: Any) -> np.dtype:
    """The observations' dtype: float64 (the Rust values) or float32 (cast)."""
    dtype = np.dtype(obs_dtype)
    if dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
        raise _native.LegibleError(f"invalid `obs_dtype` = {obs_dtype!r}: float64 or float32")
    return dtype


class _RustEnv(gymnasium.Env):
    """What :class:`TwoBlock` and :class:`ButtonPress` share: a Rust step environment
    (``self._env``) on flat float64 observations, given as a dict by ``self.layout`` or flat,
    and seeded as ``reset`` documents."""

    _env: Any
    _dtype: np.dtype
    flat: bool
    layout: List[Tuple[str, int, int]]

    @property
    def native(self) -> Any:
        """The Rust environment underneath (flat arrays, no Gymnasium checks)."""
        return self._env

    @property
    def config(self) -> Dict[str, Any]:
        """The Rust config the environment runs with, as a dict."""
        return json.loads(self._env.config_json)

    def _obs(self, flat: np.ndarray) -> Union[np.ndarray, Dict[str, np.ndarray]]:
        if self._dtype != np.float64:
            flat = flat.astype(self._dtype)
        if self.flat:
            return flat
        return {k: flat[a:b] for k, a, b in self.layout}

    def _reset_native(self, seed: Optional[int]) -> Tuple[np.ndarray, int]:
        """``(flat obs, the Rust seed)``: ``seed`` itself, or drawn from ``np_random`` (seeded
        with 0 if the environment was never seeded, so runs repeat)."""
        if seed is not None:
            # Rust first: a seed out of 0..2**64 is its ValueError, with nothing changed.
            flat = self._env.reset(seed)
            super().reset(seed=int(seed))
            return flat, int(seed)
        super().reset(seed=0 if self._np_random is None else None)
        rust_seed = int(self.np_random.integers(2**63))
        return self._env.reset(rust_seed), rust_seed

    def _step_native(self, action: Any) -> Tuple[Any, float, bool, bool, Dict[str, Any]]:
        flat, reward, terminated, truncated, info = self._env.step(
            np.asarray(action, dtype=np.float64)
        )
        return self._obs(flat), reward, terminated, truncated, info

    def render(self) -> None:
        """No rendering (``render_mode`` is ``None``)."""
        return None

    def close(self) -> None:
        """Nothing to release (idempotent)."""
        self._closed = True


class TwoBlock(_RustEnv):
    """The GLMM two-block pick task (GLMM §5.1) as a Gymnasium environment, stepped in Rust.

    A Panda (or any 7-DOF arm with a two-finger gripper from a URDF) on a table in front of
    two to five cubes. Actions are ``[dx, dy, dz, grip]`` in [-1, 1]: a TCP move of up to 5 cm
    per axis per step (20 Hz) and +1 close / -1 open. Reward 1 when a cube is lifted 4 cm
    above the table (success), else 0. ``terminated`` = success or failure (a link sunk into
    the table, with ``table_contact="end_episode"``), ``truncated`` = ``horizon`` steps taken;
    both may be true on one step. Steps after the end are not refused (as in Rust).

    The same seed and actions give the Rust environment's observations bit for bit
    (``glmm_sim::TwoBlockEnv::reset(seed)``, ``step(action)``).

    Args:
        n_cubes: 2..=5; the study's scene (``TwoBlockConfig::with_goals``): two cubes at
            y = +-0.1, or a row at x = 0 with 0.2 m between neighbours.
        robot_urdf: a URDF file instead of the bundled Panda (7-DOF arm, two prismatic fingers).
        urdf_options: ``UrdfLoadOptions`` as a dict (``mesh_dir``, ``packages``,
            ``visual_meshes``, ``mesh_colliders``).
        robot_links: the link and joint names, if not Franka's (``base_link``, ``tcp_link``,
            ``hand_link``, ``finger_links``, ``finger_joints``).
        grasp_rule: ``"between_pads"`` (default) or ``"proximity"``.
        grasp: the whole ``GraspConfig`` as a dict (``rule``, ``min_pad_overlap``,
            ``max_normal_angle``).
        table_contact: ``"end_episode"`` (default), ``"report"`` or ``"ignore"``.
        table_contact_tolerance: penetration depth that still counts as contact (m, 0.001).
        horizon: episode length in steps (400; at least 2 for ``check_env``).
        placement_noise: cube placement noise half-range in x and y (m, 0.02).
        joint_noise: std of the initial joint noise (rad, 0.02).
        yaw_noise: cube yaw noise half-range (rad, 0).
        config: a raw ``TwoBlockConfig`` overlay (dict), merged under the named arguments.
        flat: observations as one array (Rust layout order) instead of a dict.
        obs_dtype: ``np.float64`` (default, the Rust values) or ``np.float32`` (cast).
        render_mode: only ``None`` (no rendering).

    Raises:
        ValueError: an unknown config key or a value out of range (the Rust message).
        FileNotFoundError: ``robot_urdf`` does not exist.
    """

    metadata = {"render_modes": [], "render_fps": 20}

    def __init__(
        self,
        n_cubes: int = 2,
        *,
        robot_urdf: Optional[Union[str, os.PathLike]] = None,
        urdf_options: Optional[Mapping[str, Any]] = None,
        robot_links: Optional[Mapping[str, Any]] = None,
        grasp_rule: Optional[str] = None,
        grasp: Optional[Mapping[str, Any]] = None,
        table_contact: Optional[str] = None,
        table_contact_tolerance: Optional[float] = None,
        horizon: Optional[int] = None,
        placement_noise: Optional[float] = None,
        joint_noise: Optional[float] = None,
        yaw_noise: Optional[float] = None,
        config: Optional[Mapping[str, Any]] = None,
        flat: bool = False,
        obs_dtype: Any = np.float64,
        render_mode: Optional[str] = None,
    ) -> None:
        _no_render(render_mode)
        overlay = make_overlay(
            robot_urdf=robot_urdf,
            urdf_options=urdf_options,
            robot_links=robot_links,
            grasp_rule=grasp_rule,
            grasp=grasp,
            table_contact=table_contact,
            table_contact_tolerance=table_contact_tolerance,
            horizon=horizon,
            placement_noise=placement_noise,
            joint_noise=joint_noise,
            yaw_noise=yaw_noise,
            config=config,
        )
        self._dtype = _obs_dtype(obs_dtype)
        self._env = _native.TwoBlockEnv(n_cubes, overlay)
        self.render_mode = None
        self.flat = bool(flat)
        self.n_cubes = self._env.n_cubes
        self.horizon = self._env.horizon
        self.layout = self._env.layout()
        dict_space, flat_space = _spaces(self.layout, self._env.gripper_range, self._dtype)
        self.observation_space = flat_space if self.flat else dict_space
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float64)
        self._closed = False

    @property
    def cube_start_positions(self) -> np.ndarray:
        """The cube centres at the last reset, ``(n_cubes, 3)``: the goals of Eq. 8."""
        return self._env.cube_start_positions

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[Any, Dict[str, Any]]:
        """Starts an episode. With ``seed`` the Rust seed is ``seed`` itself (the same bits as
        ``TwoBlockEnv::reset(seed)``); without, it is drawn from ``self.np_random``, which is
        seeded with 0 if the environment was never seeded (so runs repeat).

        Returns:
            ``(obs, info)``, ``info = {"seed": the Rust seed, "cube_start": (n_cubes, 3)}``.
        """
        flat, rust_seed = self._reset_native(seed)
        return self._obs(flat), {"seed": rust_seed, "cube_start": self._env.cube_start_positions}

    def step(self, action: Any) -> Tuple[Any, float, bool, bool, Dict[str, Any]]:
        """One control step; see the class docstring. ``info`` holds ``success``, ``lifted``
        (the lifted cube's index or None), ``held``, ``ik_converged``, ``velocity_limited``,
        ``physics_steps``, ``table_penetration`` (depth in m or None), ``penetrating_link``,
        ``failure`` (``"table_penetration"`` or None) and ``step``.

        Raises:
            ValueError: not 4 numbers, or a NaN/inf entry (the environment is unchanged).
        """
        return self._step_native(action)


class TwoBlockVectorEnv(VectorEnv):
    """``num_envs`` :class:`TwoBlock` environments stepped together in Rust, on
    ``num_threads`` threads with the GIL released (a ``gymnasium.vector.VectorEnv``).

    Autoreset follows ``autoreset_mode`` (``metadata["autoreset_mode"]``), as Gymnasium's
    ``SyncVectorEnv`` does:

    - ``NEXT_STEP`` (default): the step after a sub-environment's episode ended resets it
      instead, ignoring its action, and returns the reset observation with reward 0 and both
      flags false.
    - ``SAME_STEP``: the step that ends an episode resets at once; it returns the step's reward
      and flags with the reset observation, and ``infos["final_obs"]`` (an object array, the
      episode's last observation where ``infos["_final_obs"]``) and ``infos["final_info"]``
      (``{"success", "_success"}`` of those sub-environments).
    - ``DISABLED``: no autoreset; reset ended sub-environments with
      ``reset(options={"reset_mask": mask})``. Stepping one that ended raises ``ValueError``.

    An autoreset's seed is the next of ``autoreset_seeds(s)``, ``s`` the sub-environment's last
    explicit seed, so a run repeats exactly; each sub-environment's bits are a single
    :class:`TwoBlock`'s on the same seeds and actions, for any thread count.

    Args:
        num_envs: the number of sub-environments (at least 1).
        num_threads: threads stepping the batch, the calling one included, in 1..=256
            (default: the machine's available parallelism, at most ``num_envs``). Between steps
            the workers spin up to ``spin_us`` µs for the next one, then sleep.
        spin_us: the workers' spin budget in µs (default 200, at most 100 000); 0 sleeps at
            once, for a policy that thinks long between steps and wants the core.
        autoreset_mode: a ``gymnasium.vector.AutoresetMode`` or its value (``"NextStep"``,
            ``"SameStep"``, ``"Disabled"``).
        **kwargs: the scene, as for :class:`TwoBlock` (``n_cubes``, ``robot_urdf``, ...,
            ``flat``, ``obs_dtype``).

    ``reset(seed=s)`` seeds sub-environment i with ``s + i`` (an int) or ``s[i]`` (a list);
    without a seed they come from ``self.np_random`` (seeded with 0 if never seeded).
    ``reset(options={"reset_mask": mask})`` (a ``(num_envs,)`` bool array with a True) resets
    only those sub-environments, the others' rows repeating their last observations.
    ``step(actions)`` takes ``(num_envs, 4)`` and returns ``(obs, rewards, terminations,
    truncations, infos)`` with ``infos = {"success": (num_envs,) bool, "_success": all True}``
    (and the ``final_*`` keys above with ``SAME_STEP``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        *,
        num_threads: Optional[int] = None,
        spin_us: Optional[int] = None,
        autoreset_mode: Union[AutoresetMode, str] = AutoresetMode.NEXT_STEP,
        n_cubes: int = 2,
        flat: bool = False,
        obs_dtype: Any = np.float64,
        render_mode: Optional[str] = None,
        **kwargs: Any,
    ) -> None:
        _no_render(render_mode)
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            names = ", ".join(repr(m.value) for m in AutoresetMode)
            raise _native.LegibleError(
                f"invalid `autoreset_mode` = {autoreset_mode!r}: an AutoresetMode or one of {names}"
            ) from None
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        overlay = make_overlay(**kwargs)
        self._dtype = _obs_dtype(obs_dtype)
        self._vec = _native.TwoBlockVecEnv(
            n_cubes, overlay, num_envs, num_threads, _NATIVE_MODES[mode], spin_us
        )
        self.num_envs = self._vec.num_envs
        self.num_threads = self._vec.num_threads
        self.spin_us = self._vec.spin_us
        self.n_cubes = self._vec.n_cubes
        self.horizon = self._vec.horizon
        self.layout = self._vec.layout()
        self.flat = bool(flat)
        self.render_mode = None
        dict_space, flat_space = _spaces(self.layout, self._vec.gripper_range, self._dtype)
        self.single_observation_space = flat_space if self.flat else dict_space
        self.single_action_space = spaces.Box(-1.0, 1.0, (4,), np.float64)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    @property
    def native(self) -> "_native.TwoBlockVecEnv":
        """The Rust vector environment underneath."""
        return self._vec

    @property
    def cube_start_positions(self) -> np.ndarray:
        """Each sub-environment's cube centres at its last reset, ``(num_envs, n_cubes, 3)``."""
        return self._vec.cube_start_positions

    def _obs(self, flat: np.ndarray) -> Union[np.ndarray, Dict[str, np.ndarray]]:
        if self._dtype != np.float64:
            flat = flat.astype(self._dtype)
        if self.flat:
            return flat
        return {k: flat[:, a:b] for k, a, b in self.layout}

    def reset(
        self,
        *,
        seed: Optional[Union[int, Sequence[int]]] = None,
        options: Optional[Dict[str, Any]] = None,
    ) -> Tuple[Any, Dict[str, Any]]:
        """Resets every sub-environment; see the class docstring for the seeds.

        Returns:
            ``(obs, info)``, ``info = {"seed": (num_envs,) uint64, "_seed": all True}``.
        """
        mask = None
        if options and "reset_mask" in options:
            mask = options["reset_mask"]
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_:
                raise _native.LegibleError(
                    f"`options['reset_mask']` must be a numpy bool array, got {type(mask).__name__}"
                    + (f" of {mask.dtype}" if isinstance(mask, np.ndarray) else "")
                )
            if mask.shape != (self.num_envs,):
                raise _native.LegibleError(
                    f"`options['reset_mask']` must have shape ({self.num_envs},), got {mask.shape}"
                )
            if not mask.any():
                raise _native.LegibleError(
                    "`options['reset_mask']` must have at least one True entry"
                )
        reseed = None
        if seed is None:
            if self._np_random is None:
                self._np_random, self._np_random_seed = seeding.np_random(0)
            seeds = [int(s) for s in self.np_random.integers(2**63, size=self.num_envs)]
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            reseed = int(seed)
            seeds = [reseed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise _native.LegibleError(
                    f"`seed`: expected {self.num_envs} seeds, got {len(seeds)}"
                )
        # Rust first: a seed out of 0..2**64 is its ValueError, with nothing changed.
        flat = self._vec.reset(seeds, None if mask is None else [bool(m) for m in mask])
        if reseed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(reseed)
        reset = np.ones(self.num_envs, dtype=bool) if mask is None else mask.copy()
        info = {"seed": np.where(reset, np.array(seeds, dtype=np.uint64), 0), "_seed": reset}
        return self._obs(flat), info

    def step(self, actions: Any) -> Tuple[Any, np.ndarray, np.ndarray, np.ndarray, Dict[str, Any]]:
        """Steps (or autoresets) every sub-environment with its row of ``actions``
        ``(num_envs, 4)``, in Rust with the GIL released.

        Raises:
            ValueError: a wrong shape or a NaN/inf action, or (``DISABLED``) a sub-environment
                whose episode ended and was not reset (nothing is stepped).
        """
        flat, reward, terminated, truncated, success, final = self._vec.step(
            np.asarray(actions, dtype=np.float64)
        )
        infos: Dict[str, Any] = {"success": success, "_success": np.ones(self.num_envs, dtype=bool)}
        if final is not None:
            ended = terminated | truncated
            if ended.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                rows = self._obs(final)
                for i in np.flatnonzero(ended):
                    final_obs[i] = (
                        rows[i] if self.flat else {k: v[i] for k, v in rows.items()}
                    )
                infos["final_obs"], infos["_final_obs"] = final_obs, ended.copy()
                infos["final_info"] = {"success": np.where(ended, success, False),
                                       "_success": ended.copy()}
                infos["_final_info"] = ended.copy()
        return self._obs(flat), reward, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing beyond what dropping the Rust object releases."""


_NATIVE_MODES = {
    AutoresetMode.NEXT_STEP: "next_step",
    AutoresetMode.SAME_STEP: "same_step",
    AutoresetMode.DISABLED: "disabled",
}

_BUTTONS = {"red": "Red", "yellow": "Yellow"}


class ButtonPress(_RustEnv):
    """Busch et al.'s button scene (§3.1.1) as a Gymnasium environment, stepped in Rust
    (``glmm_sim::ButtonPressEnv``, bit for bit).

    A Panda (or a 7-DOF URDF arm) above a table with a red (``buttonA``, +y) and a yellow
    (``buttonB``, -y) button 10 cm apart. Actions are ``[dx, dy, dz]`` in [-1, 1]: the TCP goal
    moves by ``max_step`` (5 mm) per unit and axis, IK (gripper down) follows, kinematically.
    Reward +1 when the TCP reaches the target button's top, -1 for the other one; either press
    ends the episode (``terminated``); ``truncated`` at ``horizon`` steps.

    Observations: ``robot0_eef_pos`` (3), ``robot0_joint_pos`` (7), ``buttonA_pos`` (3),
    ``buttonB_pos`` (3), ``target`` (one-hot ``[red, yellow]``), as a dict or, with
    ``flat=True``, one array of 18 in that order. :meth:`path` gives the episode's TCP path and
    its times for ``legible.metrics.GoalPosterior``.

    Args:
        target: ``"red"``, ``"yellow"`` or ``None`` (default: drawn from each reset's seed).
        horizon: episode length in steps (300).
        max_step: TCP goal displacement per unit action (m, 0.005).
        dt: the time between two path samples (s, 0.01).
        robot_urdf, urdf_options, robot_links: the arm, as for :class:`TwoBlock`.
        config: a raw ``ButtonPressConfig`` overlay (dict), merged under the named arguments.
        flat, obs_dtype, render_mode: as for :class:`TwoBlock`.

    Raises:
        ValueError: an unknown config key, a value out of range, unreachable buttons.
        FileNotFoundError: ``robot_urdf`` does not exist.
    """

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(
        self,
        *,
        target: Optional[str] = None,
        horizon: Optional[int] = None,
        max_step: Optional[float] = None,
        dt: Optional[float] = None,
        robot_urdf: Optional[Union[str, os.PathLike]] = None,
        urdf_options: Optional[Mapping[str, Any]] = None,
        robot_links: Optional[Mapping[str, Any]] = None,
        config: Optional[Mapping[str, Any]] = None,
        flat: bool = False,
        obs_dtype: Any = np.float64,
        render_mode: Optional[str] = None,
    ) -> None:
        _no_render(render_mode)
        if target is not None and target not in _BUTTONS:
            raise _native.LegibleError(f"invalid `target` = {target!r}: one of red, yellow")
        robot = make_overlay(robot_urdf=robot_urdf, urdf_options=urdf_options,
                             robot_links=robot_links)
        named: Dict[str, Any] = {}
        if robot is not None:
            named["scene"] = json.loads(robot)
        for key, value in (("horizon", horizon), ("max_step", max_step), ("dt", dt)):
            if value is not None:
                if isinstance(value, float) and not math.isfinite(value):
                    raise _native.LegibleError(f"invalid `{key}` = {value}: must be finite")
                named[key] = value
        if target is not None:
            named["target"] = _BUTTONS[target]
        if config is not None and not isinstance(config, Mapping):
            raise _native.LegibleError(f"`config` must be a dict, got {config!r}")
        o = _merge(dict(config or {}), named)
        try:
            overlay = json.dumps(o, allow_nan=False) if o else None
        except (TypeError, ValueError) as e:
            raise _native.LegibleError(f"invalid config overlay: {e}") from None
        self._dtype = _obs_dtype(obs_dtype)
        self._env = _native.ButtonPressEnv(overlay)
        self.render_mode = None
        self.flat = bool(flat)
        self.horizon = self._env.horizon
        self.layout = self._env.layout()
        lo_q, hi_q = self._env.joint_limits
        parts: Dict[str, spaces.Box] = {}
        for key, a, b in self.layout:
            if key == "robot0_joint_pos":
                low, high = lo_q, hi_q
            elif key == "target":
                low, high = np.zeros(2), np.ones(2)
            else:
                low, high = np.full(b - a, -np.inf), np.full(b - a, np.inf)
            parts[key] = spaces.Box(low.astype(self._dtype), high.astype(self._dtype),
                                    (b - a,), self._dtype)
        dict_space = spaces.Dict(parts)
        flat_space = spaces.Box(
            np.concatenate([parts[k].low for k, _, _ in self.layout]),
            np.concatenate([parts[k].high for k, _, _ in self.layout]),
            dtype=self._dtype,
        )
        self.observation_space = flat_space if self.flat else dict_space
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float64)

    def path(self) -> Tuple[np.ndarray, np.ndarray]:
        """This episode's TCP path ``(n, 3)`` (the reset position first) and times ``(n,)``."""
        return self._env.path()

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[Any, Dict[str, Any]]:
        """Starts an episode at the home pose; seeds as for :meth:`TwoBlock.reset`.

        Returns:
            ``(obs, info)``, ``info = {"seed": the Rust seed, "target": 0 red | 1 yellow}``.
        """
        flat, rust_seed = self._reset_native(seed)
        return self._obs(flat), {"seed": rust_seed, "target": self._env.target}

    def step(self, action: Any) -> Tuple[Any, float, bool, bool, Dict[str, Any]]:
        """One control step; ``info = {"pressed": 0 | 1 | None, "ik_converged", "step"}``.

        Raises:
            ValueError: not 3 numbers, or a NaN/inf entry (the environment is unchanged).
        """
        return self._step_native(action)


class ButtonScene:
    """Busch et al.'s button scene (§3.1.1), episodic (``glmm_sim::ButtonScene``, bit for bit):
    the arm (robot base frame) in front of a red (index 0, +y) and a yellow (index 1, -y)
    button. With ``legible.viapoint`` and ``legible.pibb`` it is what Busch's optimiser runs.

    Args:
        config: a ``ButtonSceneConfig`` overlay (dict): ``table_height``, ``buttons_center``,
            ``button_separation``, ``button_radius``, ``button_height``, ``press_tolerance``,
            ``home_q``, ``ik``, ``robot``.
        robot_urdf, urdf_options, robot_links: the arm, as for :class:`TwoBlock`.

    Raises:
        ValueError: an unknown key, a value out of range, a button the arm cannot reach.
        FileNotFoundError: ``robot_urdf`` does not exist.
    """

    def __init__(
        self,
        config: Optional[Mapping[str, Any]] = None,
        *,
        robot_urdf: Optional[Union[str, os.PathLike]] = None,
        urdf_options: Optional[Mapping[str, Any]] = None,
        robot_links: Optional[Mapping[str, Any]] = None,
    ) -> None:
        robot = make_overlay(robot_urdf=robot_urdf, urdf_options=urdf_options,
                             robot_links=robot_links)
        if config is not None and not isinstance(config, Mapping):
            raise _native.LegibleError(f"`config` must be a dict, got {config!r}")
        o = _merge(dict(config or {}), json.loads(robot) if robot else {})
        try:
            overlay = json.dumps(o, allow_nan=False) if o else None
        except (TypeError, ValueError) as e:
            raise _native.LegibleError(f"invalid config overlay: {e}") from None
        self._scene = _native.ButtonScene(overlay)

    @property
    def config(self) -> Dict[str, Any]:
        """The ``ButtonSceneConfig``, as a dict."""
        return json.loads(self._scene.config_json)

    @property
    def home_q(self) -> np.ndarray:
        """The home joints ``(7,)`` (Franka's ready pose by default)."""
        return self._scene.home_q

    @property
    def home_tcp(self) -> np.ndarray:
        """The TCP at home ``(3,)``."""
        return self._scene.home_tcp

    def button_position(self, button: int) -> np.ndarray:
        """The centre of a button's top surface ``(3,)``: 0 red, 1 yellow."""
        return self._scene.button_position(button)

    def button_at(self, p: Any) -> Optional[int]:
        """The button whose top surface the point ``p`` ``(3,)`` reaches, or None."""
        return self._scene.button_at(np.asarray(p, dtype=np.float64))

    def play(self, times: Any, q: Any) -> Dict[str, Any]:
        """Plays joints ``q`` ``(T, 7)`` at ``times`` ``(T,)`` and finds the first press.

        Returns:
            ``{"t_robot", "pressed", "press_index", "times", "tcp" (T, 3), "q" (T, 7),
            "limits_clamped"}``; ``t_robot`` is relative to ``times[0]``, interpolated.
        """
        return self._scene.play(np.asarray(times, dtype=np.float64),
                                np.asarray(q, dtype=np.float64))

    def task_path_to_joints(self, times: Any, tcp: Any) -> Tuple[np.ndarray, Dict[str, Any]]:
        """IK of the TCP path ``tcp`` ``(T, 3)`` at ``times`` ``(T,)`` (gripper down),
        warm-started from home, then from each solution.

        Returns:
            ``(q (T, 7), {"converged": bool, "residual": float})``, the worst IK status.
        """
        return self._scene.task_path_to_joints(np.asarray(times, dtype=np.float64),
                                               np.asarray(tcp, dtype=np.float64))


if BUTTON_PRESS_ID not in gymnasium.registry:
    gymnasium.register(BUTTON_PRESS_ID, entry_point="legible.envs:ButtonPress")

if TWO_BLOCK_ID not in gymnasium.registry:
    gymnasium.register(
        TWO_BLOCK_ID,
        entry_point="legible.envs:TwoBlock",
        vector_entry_point="legible.envs:TwoBlockVectorEnv",
    )
