"""Type stubs of the Rust extension module ``gimbal_gym._core`` (checked by mypy.stubtest)."""

from collections.abc import Mapping
from typing import Any, final

from typing_extensions import Self, disjoint_base

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "__version__",
    "InvalidConfigError",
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
    "run",
    "tune",
    "evaluate",
    "tracking",
    "frequency_response",
    "percent_decrease",
]

__version__: str
DEFAULT_PHYSICS_DT: float

class InvalidConfigError(ValueError):
    field: str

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

@disjoint_base
class Controller:
    def __new__(cls, kind: str, config: Mapping[str, Any] | str | None = None) -> Self: ...
    @property
    def config(self) -> dict[str, Any]: ...
    def reset(self) -> None: ...
    def step(self, reference: ArrayLike, measured: Mapping[str, Any], t: float = 0.0) -> _Array: ...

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
def tune(controller: str = "pid", max_evals: int = 300, progress: Any | None = None) -> dict[str, Any]: ...
def evaluate(reference: Mapping[str, Any] | str, t: ArrayLike) -> tuple[_Array, _Array, _Array]: ...
def tracking(e: ArrayLike) -> dict[str, float]: ...
def frequency_response(t: ArrayLike, y: ArrayLike, reference: Mapping[str, Any] | str, cycles: float = 2.0) -> dict[str, Any]: ...
def percent_decrease(base: float, value: float) -> float: ...
