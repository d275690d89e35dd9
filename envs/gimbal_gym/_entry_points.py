"""The vector entry points that ``gimbal_gym`` registers with gymnasium: ``gymnasium.make_vec(id,
vectorization_mode="vector_entry_point")`` builds the native vector env
(:mod:`gimbal_gym.vector`), or with ``address="HOST:PORT"`` a remote one on a gimbal-gym server
(:mod:`gimbal_gym.remote`). Each module is imported when it is used."""

from __future__ import annotations

from typing import Any


def _vector_entry(task: str, num_envs: int = 1, address: str | None = None, token: str | None = None, **kwargs: Any):
    if address is None:
        if kwargs.get("tls_ca") is not None:
            raise ValueError("tls_ca needs address= (a remote server)")
        kwargs.pop("tls_ca", None)
        from . import vector

        return getattr(vector, f"{task}VectorEnv")(num_envs=num_envs, **kwargs)
    if kwargs.get("max_episode_steps") is None:
        kwargs.pop("max_episode_steps", None)
    from .remote import RemoteVectorEnv

    return RemoteVectorEnv(address, f"gimbal_gym/{task}-v0", num_envs, token=token, **kwargs)


def compensation_vector_env(**kwargs: Any):
    """The registered vector entry point of Compensation-v0: remote with ``address=``, else native."""
    return _vector_entry("Compensation", **kwargs)


def tracking_vector_env(**kwargs: Any):
    """The registered vector entry point of Tracking-v0: remote with ``address=``, else native."""
    return _vector_entry("Tracking", **kwargs)


def stabilization_vector_env(**kwargs: Any):
    """The registered vector entry point of Stabilization-v0: remote with ``address=``, else native."""
    return _vector_entry("Stabilization", **kwargs)
