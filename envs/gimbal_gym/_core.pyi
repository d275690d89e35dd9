"""Type stubs of the Rust extension module ``gimbal_gym._core`` (checked by mypy.stubtest)."""

import os
from collections.abc import Mapping, Sequence
from typing import Any, final

from typing_extensions import Self, disjoint_base

import gymnasium.error
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "__version__",
    "SERVER_OBSERVATIONS",
    "Server",
    "RpcClient",
    "RpcStreamError",
    "read_step_response",
    "InvalidConfigError",
    "EndedEnvError",
    "NonFiniteError",
    "SingularSystemError",
    "Params",
    "forward",
    "inverse",
    "reduced",
    "energy",
    "simulate",
    "t2v",
    "DEFAULT_PHYSICS_DT",
    "RandomizationSpec",
    "Plant",
    "sample",
    "paper_torques",
    "Controller",
    "preset",
    "calibration",
    "calibrate",
    "protocol",
    "shipped_presets",
    "tune_adrc",
    "peak_error",
    "PROTOCOL_JSON",
    "PEAK_METRICS",
    "run",
    "_restore_controller",
    "tune",
    "evaluate",
    "reference",
    "paper_reference",
    "reference_edges",
    "PAPER_REFERENCES",
    "PAPER_TABLES",
    "CONTROLLERS",
    "tracking",
    "frequency_response",
    "percent_decrease",
    "Batch",
    "raw_throughput",
    "full_reset_cost",
    "MLP",
    "train",
    "dataset",
    "observation_layout",
    "OBS_BOUND",
    "MAX_ENVS",
    "MAX_THREADS",
    "PRESETS",
    "TASK_KEYS",
    "REGIMES",
    "NN_INPUTS",
    "PLANT_KEYS",
    "OBS_DIMS",
    "BATCH_FIELDS",
    "FIELDS",
    "RESULT_FIELDS",
    "INFO_KEYS",
    "INFO_SOURCES",
    "POLYNOMIAL_BASIS",
    "PAPER_POLYNOMIAL",
    "polynomial_regressors",
    "EPISODE_INFO",
    "EPISODE_SOURCES",
    "RESET_SOURCES",
    "RESET_OPTIONS",
    "WIRE_OBSERVATIONS",
    "PLANT_PARAMS",
    "PLANT_PARAM_NAMES",
]

__version__: str
DEFAULT_PHYSICS_DT: float

class InvalidConfigError(ValueError):
    field: str

class EndedEnvError(InvalidConfigError, gymnasium.error.ResetNeeded): ...

class NonFiniteError(ValueError):
    field: str

class SingularSystemError(ArithmeticError): ...

_ParamsLike = Params | Mapping[str, Any] | None
_Array = NDArray[np.float64]

@final
class Params:
    def __new__(cls) -> Params: ...
    @staticmethod
    def default() -> Params: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Params: ...
    @staticmethod
    def from_json(s: str) -> Params: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_json(self) -> str: ...
    def ideal(self) -> Params: ...
    def replace(self, **changes: Any) -> Params: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...

def forward(
    state: ArrayLike,
    torque: ArrayLike,
    params: _ParamsLike = None,
    base: Mapping[str, ArrayLike] | None = None,
    friction: ArrayLike | None = None,
    model: str = "consistent",
) -> tuple[_Array, _Array]: ...
def inverse(
    state: ArrayLike,
    qdd: ArrayLike,
    params: _ParamsLike = None,
    base: Mapping[str, ArrayLike] | None = None,
    friction: ArrayLike | None = None,
    model: str = "consistent",
) -> tuple[_Array, _Array]: ...
def reduced(
    state: ArrayLike,
    params: _ParamsLike = None,
    base: Mapping[str, ArrayLike] | None = None,
    friction: ArrayLike | None = None,
    model: str = "consistent",
) -> tuple[_Array, _Array]: ...
def energy(
    state: ArrayLike,
    params: _ParamsLike = None,
    euler321: ArrayLike | None = None,
    model: str = "consistent",
) -> tuple[Any, Any]: ...
def simulate(
    state0: ArrayLike,
    inputs: ArrayLike,
    dt: float = 0.001,
    input: str = "torque",
    params: _ParamsLike = None,
    base: Mapping[str, ArrayLike] | None = None,
    friction: ArrayLike | None = None,
    model: str = "consistent",
    physics_dt: float | None = None,
    current0: ArrayLike | None = None,
    current_model: str = "exact",
    reactions: bool = False,
) -> dict[str, _Array]: ...
def t2v(torque: ArrayLike, rate: ArrayLike, axis: str = "yaw", params: _ParamsLike = None) -> Any: ...

_SpecLike = RandomizationSpec | str | Mapping[str, Any] | None

@final
class RandomizationSpec:
    def __new__(cls) -> RandomizationSpec: ...
    @staticmethod
    def preset(name: str) -> RandomizationSpec: ...
    @staticmethod
    def from_json(s: str) -> RandomizationSpec: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> RandomizationSpec: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    def sample(self, seed: int, env_index: int = 0, episode: int = 0) -> dict[str, Any]: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...

def sample(spec: _SpecLike, seed: int, env_index: int = 0, episode: int = 0) -> dict[str, Any]: ...
def paper_torques(state: ArrayLike) -> _Array: ...

@final
class Plant:
    def __new__(
        cls,
        params: _ParamsLike = None,
        spec: _SpecLike = None,
        seed: int = 0,
        env_index: int = 0,
        plant: Mapping[str, Any] | None = None,
    ) -> Plant: ...
    @property
    def config(self) -> dict[str, Any]: ...
    @property
    def episode(self) -> int: ...
    @property
    def signals(self) -> dict[str, Any]: ...
    def reset(self, state: ArrayLike | None = None, episode: int | None = None) -> dict[str, Any]: ...
    def step(self, command: ArrayLike) -> dict[str, Any]: ...
    def run(self, commands: ArrayLike) -> dict[str, Any]: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __setstate__(self, state: str) -> None: ...

@disjoint_base
class Controller:
    def __new__(cls, kind: str, config: Mapping[str, Any] | str | None = None, regime: str = "tuned") -> Self: ...
    @property
    def config(self) -> dict[str, Any]: ...
    def reset(self) -> None: ...
    def step(self, reference: ArrayLike, measured: Mapping[str, Any], t: float = 0.0) -> _Array: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __setstate__(self, state: str) -> None: ...

def _restore_controller(cls: type[Controller], config: str) -> Controller: ...
def run(
    controller: Controller,
    reference: Mapping[str, Any] | str,
    duration: float,
    spec: _SpecLike = None,
    seed: int = 0,
    env_index: int = 0,
    episode: int = 0,
    plant: Mapping[str, Any] | None = None,
) -> dict[str, Any]: ...
def preset(controller: str, regime: str = "tuned") -> dict[str, Any]: ...

PROTOCOL_JSON: str
PEAK_METRICS: list[str]

def protocol() -> dict[str, Any]: ...
def shipped_presets() -> dict[str, Any]: ...
def calibration(controller: Any, elevation: str = "cosine") -> dict[str, Any]: ...
def calibrate(progress: Any | None = None, elevation: str = "cosine") -> dict[str, Any]: ...
def tune(
    controller: str = "pid", max_evals: int = 300, progress: Any | None = None, regime: str = "tuned"
) -> dict[str, Any]: ...
def tune_adrc(
    objective: str = "pulse",
    feedforward: bool = False,
    band_hz: tuple[float, float] | None = None,
    elevation: str = "cosine",
    progress: Any | None = None,
) -> dict[str, Any]: ...
def peak_error(
    metric: str, t: ArrayLike, r: ArrayLike, y: ArrayLike, amplitude: float, freq_hz: float, from_s: float = 1.0
) -> float | None: ...
def evaluate(reference: Mapping[str, Any] | str, t: ArrayLike) -> tuple[_Array, _Array, _Array]: ...
def reference(kind: str, fields: Mapping[str, Any]) -> dict[str, Any]: ...
def paper_reference(name: str, arg: float | None = None) -> dict[str, dict[str, Any]]: ...
def reference_edges(reference: Mapping[str, Any] | str, duration: float) -> list[tuple[float, float, float]]: ...

PAPER_REFERENCES: tuple[str, ...]
PAPER_TABLES: tuple[tuple[str, int, str, float, float], ...]
CONTROLLERS: tuple[str, ...]

def tracking(e: ArrayLike) -> dict[str, float]: ...
def frequency_response(
    t: ArrayLike, y: ArrayLike, reference: Mapping[str, Any] | str, cycles: float = 2.0
) -> dict[str, Any]: ...
def percent_decrease(base: float, value: float) -> float: ...

@final
class Batch:
    def __new__(
        cls,
        config: str,
        num_envs: int,
        autoreset: str = "next_step",
        num_threads: int | None = None,
        batch_size: int | None = None,
        kernel: str | None = None,
    ) -> Batch: ...
    def reset(
        self, seed: int | None = None, mask: list[bool] | None = None, plant_params: NDArray[np.float64] | None = None
    ) -> None: ...
    def reset_each(
        self, seeds: list[int | None], mask: list[bool] | None = None, plant_params: NDArray[np.float64] | None = None
    ) -> None: ...
    def step(self, actions: ArrayLike) -> None: ...
    def all_stepped_results(
        self, copy: bool, info_keys: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]] | None: ...
    def single_results(self) -> tuple[np.ndarray, float, bool, dict[str, Any]]: ...
    def step_vector(
        self, actions: np.ndarray, reset_once: bool, copy: bool, info_keys: int | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]] | tuple[()] | None: ...
    def step_single(
        self, action: np.ndarray, needs_reset: bool, info_keys: int | None = None
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]] | None: ...
    def plant_config(self, i: int) -> Any: ...
    def references(self, i: int) -> Any: ...
    def env_episode_key(self, i: int) -> tuple[int, int]: ...
    def query(self, name: str, env_ids: NDArray[np.int64] | None = None) -> np.ndarray: ...
    def snapshot(self, i: int) -> tuple[list[float], float, list[float]]: ...
    def send(self, actions: ArrayLike, env_ids: NDArray[np.int64]) -> None: ...
    def send_reset(self, env_ids: NDArray[np.int64], seeds: list[int | None]) -> None: ...
    def recv(self, count: int | None = None, fields: int | None = None) -> NDArray[np.int64]: ...
    def recv_arrays(
        self, count: int | None = None, fields: int | None = None
    ) -> tuple[NDArray[np.int64], dict[str, NDArray[Any]]]: ...
    def recv_vector(
        self, count: int | None = None, fields: int | None = None, info_keys: int | None = None
    ) -> (
        tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any], NDArray[np.int64]]
        | tuple[NDArray[np.int64], dict[str, NDArray[Any]]]
    ): ...
    def recv_ids(self, env_ids: NDArray[np.int64]) -> None: ...
    def close(self) -> None: ...
    @property
    def in_flight(self) -> int: ...
    @property
    def ready(self) -> int: ...
    @property
    def closed(self) -> bool: ...
    @property
    def num_threads(self) -> int: ...
    @property
    def kernel(self) -> str: ...
    @property
    def lane_steps(self) -> int: ...
    @property
    def batch_size(self) -> int: ...
    @property
    def config(self) -> str: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_scale(self) -> list[float]: ...
    @property
    def obs(self) -> NDArray[np.float32]: ...
    @property
    def final_obs(self) -> NDArray[np.float32]: ...
    @property
    def reward(self) -> _Array: ...
    @property
    def terminated(self) -> NDArray[np.bool_]: ...
    @property
    def truncated(self) -> NDArray[np.bool_]: ...
    @property
    def diverged(self) -> NDArray[np.bool_]: ...
    @property
    def stepped(self) -> NDArray[np.bool_]: ...
    @property
    def has_final(self) -> NDArray[np.bool_]: ...
    @property
    def terms(self) -> _Array: ...
    @property
    def delta_u_true(self) -> _Array: ...
    @property
    def delta_u_measured(self) -> _Array: ...
    @property
    def u_d(self) -> _Array: ...
    @property
    def torque(self) -> _Array: ...
    @property
    def saturated(self) -> NDArray[np.bool_]: ...
    @property
    def error(self) -> _Array: ...
    @property
    def state(self) -> _Array: ...
    @property
    def qdd(self) -> _Array: ...
    @property
    def episode_key(self) -> NDArray[np.int64]: ...
    @property
    def episode_return(self) -> _Array: ...
    @property
    def episode_length(self) -> NDArray[np.int64]: ...
    @property
    def episode_time(self) -> _Array: ...
    @property
    def episode_mean_abs_error_deg(self) -> _Array: ...
    @property
    def episode_max_abs_error_deg(self) -> _Array: ...
    @property
    def episode_rms_error_deg(self) -> _Array: ...
    @property
    def episode_effort_rms_nm(self) -> _Array: ...
    @property
    def episode_saturation_fraction(self) -> _Array: ...

def raw_throughput(config: str, num_envs: int, num_threads: int, steps: int, kernel: str | None = None) -> float: ...
def full_reset_cost(
    config: str, num_envs: int, num_threads: int, pairs: int, kernel: str | None = None
) -> tuple[float, float, float]: ...
def observation_layout(task: str, privileged: bool = False) -> list[tuple[str, int, str, str]]: ...

OBS_BOUND: float
MAX_ENVS: int
MAX_THREADS: int
PRESETS: tuple[str, ...]
TASK_KEYS: tuple[str, ...]
REGIMES: tuple[str, ...]
NN_INPUTS: tuple[str, ...]
PLANT_KEYS: tuple[str, ...]
OBS_DIMS: dict[str, int]
BATCH_FIELDS: tuple[tuple[str, str, str, str], ...]
FIELDS: tuple[dict[str, Any], ...]
RESULT_FIELDS: tuple[tuple[str, str], ...]
INFO_KEYS: tuple[str, ...]
INFO_SOURCES: tuple[tuple[str, str, int | None], ...]
POLYNOMIAL_BASIS: tuple[str, ...]
PAPER_POLYNOMIAL: tuple[tuple[float, float], ...]

def polynomial_regressors(state: ArrayLike) -> _Array: ...

EPISODE_INFO: str
EPISODE_SOURCES: tuple[tuple[str, str], ...]
RESET_SOURCES: tuple[tuple[str, str], ...]
RESET_OPTIONS: tuple[str, ...]
WIRE_OBSERVATIONS: tuple[tuple[int, str, str, str, bool, int | None, str], ...]
PLANT_PARAMS: tuple[tuple[str, str, str], ...]
PLANT_PARAM_NAMES: tuple[str, ...]

@final
class MLP:
    def __new__(cls, sizes: list[int] = ..., seed: int = 0) -> MLP: ...
    @staticmethod
    def from_json(s: str) -> MLP: ...
    def to_json(self) -> str: ...
    @property
    def sizes(self) -> list[int]: ...
    @property
    def n_params(self) -> int: ...
    def predict(self, x: ArrayLike) -> _Array: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...

def train(
    mlp: MLP,
    x: ArrayLike,
    y: ArrayLike,
    method: str = "lm",
    options: Mapping[str, Any] | None = None,
    progress: Any | None = None,
    preset: str = "default",
) -> tuple[MLP, dict[str, Any]]: ...
def dataset(
    randomization: _SpecLike = None,
    episodes: int = 1,
    seed: int = 0,
    duration: float = 20.0,
    residual: str = "true",
    inverse_model: str = "ideal",
    decimate: int = 1,
    reference: Mapping[str, Any] | None = None,
    coverage_deg: list[float] = ...,
    regime: str = "tuned",
    controller: Mapping[str, Any] | None = None,
    references: Sequence[Mapping[str, Any]] | None = None,
    nn_input: str = "desired_inverse",
    rollout: str = "closed_loop",
) -> tuple[_Array, _Array]: ...

# ---- the dm_env_rpc server (cargo feature `server`; docs/SERVER.md) ------------------------
SERVER_OBSERVATIONS: list[tuple[int, str]]

@final
class Server:
    def __new__(
        cls,
        host: str = "127.0.0.1",
        port: int = 0,
        token: str | None = None,
        max_worlds: int = 64,
        max_envs: int = 65536,
        max_message_mb: float = 64.0,
        worker_threads: int | None = None,
        tls_cert: str | os.PathLike[str] | None = None,
        tls_key: str | os.PathLike[str] | None = None,
        insecure: bool = False,
        max_connections: int = 1024,
        max_streams_per_connection: int = 16,
        idle_timeout: float = 300.0,
        keepalive: float = 30.0,
        keepalive_timeout: float = 20.0,
        handshake_timeout: float = 10.0,
    ) -> Server: ...
    @property
    def address(self) -> str: ...
    @property
    def tls(self) -> bool: ...
    @property
    def host(self) -> str: ...
    @property
    def port(self) -> int: ...
    @property
    def running(self) -> bool: ...
    def world_count(self) -> int: ...
    def env_count(self) -> int: ...
    def stop(self, grace: float = 2.0) -> None: ...
    def __enter__(self) -> Server: ...
    def __exit__(self, *_args: object) -> bool: ...

# ---- the remote env's transport (src/server/client.rs; gimbal_gym.remote) ----------------------
class RpcStreamError(ConnectionError):
    code: int | None
    details: str

@final
class RpcClient:
    def __new__(
        cls,
        address: str,
        token: str | None = None,
        tls_ca: bytes | None = None,
        tls_server_name: str | None = None,
        timeout: float | None = 10.0,
    ) -> RpcClient: ...
    def call(self, request: bytes) -> bytes: ...
    def step(
        self,
        action_uid: int,
        actions: NDArray[np.float64] | None,
        requested: Sequence[int],
        bound: float | None = None,
    ) -> tuple[int, dict[int, NDArray[Any]]] | bytes: ...
    def close(self) -> None: ...
    @property
    def last_response_bytes(self) -> int: ...
    @property
    def closed(self) -> bool: ...

def read_step_response(response: bytes) -> tuple[int, dict[int, NDArray[Any]]] | None: ...
