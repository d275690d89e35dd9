"""gimbal-gym: a two-axis camera gimbal simulator after Leblebicioglu et al.

The multi-body Newton-Euler forward and inverse dynamics of the paper's yaw/pitch gimbal
(Eqns 1-13, A1-A14) with the joint reactions as by-products, its brushless DC motors (Table B.II)
and a fixed-step integrator, implemented in Rust.

Conventions: state ``[psi_a, psi_a_dot, theta_m, theta_m_dot]`` (rad, rad/s), torques
``[T_a, T_e]`` (N m), reactions ``F_a/m (3), F_a/b (3), M_amx, M_amz, M_abx, M_aby`` (N, N m).
``model="consistent"`` (the default) is the energy-consistent formulation; ``model="paper"``
reproduces Appendix A exactly as printed.

The modules: ``dynamics``, ``motor``, ``disturbance``, ``randomize``, ``controllers``,
``reference``, ``metrics``, ``nn`` (loaded with the package), and ``envs`` and ``vector`` (the
Gymnasium environments), ``remote`` (the client of ``gimbal-gym serve``), ``policies`` (every
controller and policy behind one runner), ``bench`` (the benchmark suites) and the adapters
``sb3``, ``tianshou`` and ``rllib``, loaded on first use (``gg.bench.run_suite(...)``).

>>> import gimbal_gym as gg
>>> qdd, reactions = gg.dynamics.forward([0, 0, 0, 0], [0.1, 0.0])
"""

from typing import TYPE_CHECKING

import gymnasium as _gym

from . import controllers, disturbance, dynamics, metrics, motor, nn, randomize, reference
from ._core import (
    DEFAULT_PHYSICS_DT,
    EndedEnvError,
    InvalidConfigError,
    NonFiniteError,
    Params,
    Plant,
    RandomizationSpec,
    SingularSystemError,
    __version__,
)

for _name in ("Compensation", "Tracking", "Stabilization"):
    _id = f"gimbal_gym/{_name}-v0"
    if _id not in _gym.registry:
        _gym.register(
            id=_id,
            entry_point=f"gimbal_gym.envs:{_name}Env",
            # native, or remote with address="HOST:PORT" (gimbal_gym.remote)
            vector_entry_point=f"gimbal_gym._entry_points:{_name.lower()}_vector_env",
        )
del _name, _id

#: The public modules that load on first use (``gg.bench``, ``from gimbal_gym import vector``):
#: importing them all would add a few tenths of a second to ``import gimbal_gym`` (matplotlib,
#: the policies), and ``sb3``, ``tianshou`` and ``rllib`` need optional extras.
LAZY_MODULES = ("envs", "vector", "remote", "policies", "bench", "sb3", "tianshou", "rllib")

if TYPE_CHECKING:
    from . import bench, envs, policies, remote, vector

__all__ = [
    "DEFAULT_PHYSICS_DT",
    "EndedEnvError",
    "InvalidConfigError",
    "NonFiniteError",
    "Params",
    "Plant",
    "RandomizationSpec",
    "SingularSystemError",
    "__version__",
    "bench",
    "controllers",
    "disturbance",
    "dynamics",
    "envs",
    "metrics",
    "motor",
    "nn",
    "policies",
    "randomize",
    "reference",
    "remote",
    "vector",
]


def __getattr__(name: str):
    # PEP 562: the modules of LAZY_MODULES load when first named.
    if name in LAZY_MODULES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'gimbal_gym' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(LAZY_MODULES))
