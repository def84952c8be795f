"""Type stubs of the extension module ``legible._native`` (written by hand; import ``legible``)."""

from typing import Any, Callable, Dict, List, Literal, Mapping, Optional, Sequence, SupportsIndex, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class LegibleError(ValueError):
    """Bad input to a legible function; the message is the Rust crate's."""

_ArrayLike = npt.ArrayLike
_F64Array = npt.NDArray[np.float64]

def distance_legibility(path: _ArrayLike, goals: _ArrayLike, target: SupportsIndex) -> float:
    """GLMM Eq. 8 of ``path`` ``(n, 3)`` for ``goals`` ``(G, 3)`` and target index ``target``."""

def start_term(path: _ArrayLike, goals: _ArrayLike, target: SupportsIndex) -> float:
    """The start term of Eq. 8: what the start state ``path[0]`` fixes of the score."""

def trajectory_completion(t_robot: float, t_subject: float) -> float:
    """Busch et al.'s trajectory completion at prediction time, in percent."""

def summarise_rollouts(
    rollouts: Sequence[Mapping[str, Any]], normaliser: "Eq8Normaliser"
) -> Dict[str, Any]:
    """Eq. 8 summary of rollouts (dicts with path, goals, lifted, optional commanded)."""

class Eq8Normaliser:
    """Eq. 8 scores mapped linearly to [0, 1] over a fitting set, not clipped."""

    @staticmethod
    def fit_global(scores: _ArrayLike) -> "Eq8Normaliser": ...
    @staticmethod
    def fit_per_target(
        scores: _ArrayLike, targets: Sequence[SupportsIndex], n_targets: SupportsIndex
    ) -> "Eq8Normaliser": ...
    @staticmethod
    def fit_rollouts(
        rollouts: Sequence[Mapping[str, Any]], mode: Literal["global", "per_target"] = "global"
    ) -> "Eq8Normaliser": ...
    @property
    def mode(self) -> Literal["global", "per_target"]: ...
    def range(self, target: SupportsIndex) -> Tuple[float, float]: ...
    def normalise(self, score: float, target: SupportsIndex) -> float: ...

class GoalPosterior:
    """Dragan's goal posterior (Eq. 2-3) and legibility (Eq. 1)."""

    def __init__(
        self,
        goals: _ArrayLike,
        prior: Optional[_ArrayLike] = None,
        *,
        beta: float = 1.0,
        duration: Optional[float] = None,
        speed: Optional[float] = None,
        weighting: Literal["t_minus_t", "uniform", "exponential"] = "t_minus_t",
        rate: Optional[float] = None,
    ) -> None: ...
    @property
    def goals(self) -> _F64Array: ...
    @property
    def prior(self) -> _F64Array: ...
    @property
    def beta(self) -> float: ...
    def optimal_cost(self, x: _ArrayLike, goal: SupportsIndex) -> float: ...
    def posterior(self, start: _ArrayLike, q: _ArrayLike) -> _F64Array: ...
    def curves(self, times: _ArrayLike, positions: _ArrayLike) -> Tuple[_F64Array, _F64Array]: ...
    def legibility(self, times: _ArrayLike, positions: _ArrayLike, target: SupportsIndex) -> float: ...

# legible.envs (crate glmm-sim)

_Layout = List[Tuple[str, int, int]]
_Seed = SupportsIndex

def two_block_config(n_cubes: SupportsIndex, overlay_json: Optional[str] = None) -> str:
    """The TwoBlockConfig (JSON) of ``with_goals(n_cubes)`` with the JSON overlay deep-merged."""

def obs_layout(n_cubes: SupportsIndex) -> _Layout:
    """``[(key, start, stop), ...]`` of the flat observation with ``n_cubes`` cubes."""

def autoreset_seeds(seed: _Seed, n: SupportsIndex) -> List[int]:
    """The first ``n`` autoreset seeds of a vector sub-environment last reset with ``seed``."""

class TwoBlockEnv:
    """The two-block pick task in Rust, on flat float64 observations."""

    def __init__(self, n_cubes: SupportsIndex, overlay_json: Optional[str] = None) -> None: ...
    def reset(self, seed: _Seed) -> _F64Array: ...
    def step(
        self, action: _ArrayLike
    ) -> Tuple[_F64Array, float, bool, bool, Dict[str, Any]]: ...
    def run_actions(
        self, actions: _ArrayLike
    ) -> Tuple[
        _F64Array, _F64Array, npt.NDArray[np.bool_], npt.NDArray[np.bool_], npt.NDArray[np.bool_]
    ]: ...
    def observe(self) -> _F64Array: ...
    def layout(self) -> _Layout: ...
    @property
    def n_cubes(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def horizon(self) -> int: ...
    @property
    def config_json(self) -> str: ...
    @property
    def gripper_range(self) -> Tuple[float, float]: ...
    @property
    def cube_start_positions(self) -> _F64Array: ...
    @property
    def steps_taken(self) -> int: ...
    @property
    def q(self) -> _F64Array: ...
    @property
    def held(self) -> Optional[int]: ...

class TwoBlockVecEnv:
    """``num_envs`` two-block environments stepped in Rust on a thread pool, GIL released."""

    def __init__(
        self,
        n_cubes: SupportsIndex,
        overlay_json: Optional[str],
        num_envs: SupportsIndex,
        num_threads: Optional[SupportsIndex] = None,
        autoreset: str = "next_step",
        spin_us: Optional[SupportsIndex] = None,
    ) -> None: ...
    def reset(
        self, seeds: Sequence[_Seed], mask: Optional[Sequence[bool]] = None
    ) -> _F64Array: ...
    def step(
        self, actions: _ArrayLike
    ) -> Tuple[
        _F64Array,
        _F64Array,
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        Optional[_F64Array],
    ]: ...
    @property
    def autoreset(self) -> str: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def num_threads(self) -> int: ...
    @property
    def spin_us(self) -> int: ...
    @property
    def n_cubes(self) -> int: ...
    @property
    def horizon(self) -> int: ...
    @property
    def gripper_range(self) -> Tuple[float, float]: ...
    def layout(self) -> _Layout: ...
    @property
    def last_step_window(self) -> Tuple[float, float]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def cube_start_positions(self) -> _F64Array: ...

def button_press_config(overlay_json: Optional[str] = None) -> str:
    """The ButtonPressConfig (JSON) of the defaults with the JSON overlay deep-merged."""

class ButtonPressEnv:
    """Busch et al.'s button scene as a step environment in Rust, flat float64 observations."""

    def __init__(self, overlay_json: Optional[str] = None) -> None: ...
    def reset(self, seed: _Seed) -> _F64Array: ...
    def step(
        self, action: _ArrayLike
    ) -> Tuple[_F64Array, float, bool, bool, Dict[str, Any]]: ...
    def observe(self) -> _F64Array: ...
    def layout(self) -> _Layout: ...
    def path(self) -> Tuple[_F64Array, _F64Array]: ...
    @property
    def target(self) -> int: ...
    @property
    def horizon(self) -> int: ...
    @property
    def steps_taken(self) -> int: ...
    @property
    def config_json(self) -> str: ...
    @property
    def joint_limits(self) -> Tuple[_F64Array, _F64Array]: ...

class ButtonScene:
    """Busch et al.'s episodic button scene: play joint trajectories, IK TCP paths."""

    def __init__(self, overlay_json: Optional[str] = None) -> None: ...
    @property
    def home_q(self) -> _F64Array: ...
    @property
    def home_tcp(self) -> _F64Array: ...
    @property
    def config_json(self) -> str: ...
    def button_position(self, button: SupportsIndex) -> _F64Array: ...
    def button_at(self, p: _ArrayLike) -> Optional[int]: ...
    def play(self, times: _ArrayLike, q: _ArrayLike) -> Dict[str, Any]: ...
    def task_path_to_joints(
        self, times: _ArrayLike, tcp: _ArrayLike
    ) -> Tuple[_F64Array, Dict[str, Any]]: ...

# legible.pibb (crate pibb)

class PiBB:
    """PI^BB as ask/tell, with its exact JSON state."""

    def __init__(
        self,
        theta0: _ArrayLike,
        covariance: Optional[_ArrayLike] = None,
        config_json: Optional[str] = None,
    ) -> None: ...
    def ask(self) -> _F64Array: ...
    @property
    def pending_samples(self) -> Optional[_F64Array]: ...
    def tell(self, costs: _ArrayLike) -> Dict[str, Any]: ...
    def minimize(self, cost: Any, n_updates: SupportsIndex) -> Dict[str, Any]: ...
    @property
    def mean(self) -> _F64Array: ...
    @property
    def covariance(self) -> _F64Array: ...
    @property
    def n_updates(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def config_json(self) -> str: ...
    def history(self) -> List[Dict[str, Any]]: ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(json: str) -> "PiBB": ...
    def save_json(self, path: str) -> None: ...
    @staticmethod
    def load_json(path: str) -> "PiBB": ...

# legible.viapoint (crate viapoint)

VIAPOINT_N_PARAMS: int

def jerk_cost(
    positions: _ArrayLike,
    sample_dt: float,
    delta_t: float = 0.2,
    norm: Literal["abs", "squared", "euclidean"] = "abs",
) -> float:
    """The jerk cost of Busch Eq. 1 of ``positions`` ``(n, D)`` sampled every ``sample_dt``."""

def min_jerk_line(
    a: _ArrayLike, b: _ArrayLike, n: SupportsIndex, dt: float
) -> Tuple[_F64Array, _F64Array]:
    """The minimum-jerk straight line from ``a`` to ``b``: ``(times (n,), positions (n, 3))``."""

class ViapointPolicy:
    """Busch's viapoint policy: min-jerk from S to G through a viapoint set by theta = (r, alpha)."""

    def __init__(
        self, start: _ArrayLike, goal: _ArrayLike, duration: float, up: Optional[_ArrayLike] = None
    ) -> None: ...
    def viapoint(self, theta: _ArrayLike) -> _F64Array: ...
    def state_at(self, theta: _ArrayLike, t: float) -> Dict[str, _F64Array]: ...
    def sample(self, theta: _ArrayLike, dt: float) -> Dict[str, _F64Array]: ...
    def n_samples(self, dt: float) -> int: ...
    @property
    def start(self) -> _F64Array: ...
    @property
    def goal(self) -> _F64Array: ...
    @property
    def duration(self) -> float: ...

# legible.dmp (crate dmp)

class Dmp:
    """A dynamic movement primitive (dmpbbo's formulation)."""

    def __init__(
        self, start: _ArrayLike, goal: _ArrayLike, tau: float, config_json: Optional[str] = None
    ) -> None: ...
    @staticmethod
    def train(
        times: _ArrayLike,
        positions: _ArrayLike,
        regularisation: float = 0.0,
        config_json: Optional[str] = None,
    ) -> "Dmp": ...
    def integrate(
        self, dt: float, n_samples: SupportsIndex, integrator: Literal["rk4", "euler"] = "rk4"
    ) -> Dict[str, _F64Array]: ...
    def integrate_duration(
        self, duration: float, dt: float, integrator: Literal["rk4", "euler"] = "rk4"
    ) -> Dict[str, _F64Array]: ...
    weights: _F64Array
    start: _F64Array
    goal: _F64Array
    tau: float
    @property
    def n_dims(self) -> int: ...
    @property
    def n_basis(self) -> int: ...
    @property
    def n_weights(self) -> int: ...
    def phase(self, t: float) -> float: ...
    def forcing(self, s: float) -> _F64Array: ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(json: str) -> "Dmp": ...

# legible.robomimic (crate robomimic)

def read_dataset(
    path: str, n_cubes: Optional[SupportsIndex] = None
) -> Tuple[List[Dict[str, Any]], str, Dict[str, List[str]]]:
    """Reads a robomimic-layout file: ``(demos, env_args_json, masks)``."""

def make_demos(
    path: str,
    n: SupportsIndex,
    seed: _Seed,
    n_cubes: SupportsIndex,
    overlay_json: Optional[str] = None,
    demonstrator_json: Optional[str] = None,
    progress: Optional[Callable[[int, int], None]] = None,
) -> Dict[str, Any]:
    """Generates ``n`` scripted two-block demos and writes them to ``path`` (robomimic layout)."""

def write_dataset(
    path: str,
    demos: Sequence[Mapping[str, Any]],
    env_args_json: str,
    masks: Optional[Mapping[str, Sequence[str]]] = None,
) -> None:
    """Writes demos (dicts) with ``env_args_json`` and ``masks`` to ``path`` atomically."""
