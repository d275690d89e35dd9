"""A vector env whose batch runs in a ``gimbal-gym serve`` server (dm_env_rpc over gRPC).

``make_vec(address, env_id, num_envs, token=None, **env_kwargs)`` creates a world on the server
(a native batch, the same code as :mod:`gimbal_gym.vector`), joins it and returns a
``gymnasium.vector.VectorEnv`` that equals the in-process vector env step for step, bitwise:
observations, rewards, flags and the infos (numeric, the vector env's default: the step infos,
``info["episode"]``, the reset infos ``episode_key`` and ``plant_params``, and
``reset(options={"plant_params": P})``), in every autoreset mode; the server's observations
and the infos are read through the field table (``_core.WIRE_OBSERVATIONS``), as the in-process
env's are. The reset infos' ``plant`` and ``reference`` dicts (``info_plant=True`` in
process) stay on the server. It is also
what ``gymnasium.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point",
address="HOST:PORT")`` returns. Needs the ``remote`` extra (``dm-env-rpc``, for the protocol's
messages); the transport is the extension's own client (``_core.RpcClient``, a tonic client
driven by the calling thread: src/server/client.rs). The protocol mapping: docs/SERVER.md.

Over TLS (a server started with ``--tls-cert``/``--tls-key``) give ``tls_ca``: the PEM of the
certificate authority that signed the server's certificate (for a self-signed one, the
certificate itself), as a path or as the PEM text or bytes; ``tls_server_name`` overrides the
name checked against the certificate (by default the host of ``address``).

Actions outside the action space ``[-1, 1]`` are clipped before they are sent, as the in-process
envs clip them (the server, to the protocol's letter, refuses values outside its spec's bounds);
NaN or inf actions are refused before, with the in-process envs' ``NonFiniteError``, except in
the row of an env the step resets, not steps (never reset; NEXT_STEP: ended), which is sent as
zeros: as in process, its action is ignored. The rows of
``plant_params`` of envs a masked reset leaves are not read, as in process.
"""

from __future__ import annotations

import atexit
import functools
import json
import os
import sys
import weakref
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ._attributes import make_late_attributes
from ._core import (
    FIELDS,
    INFO_SOURCES,
    OBS_BOUND,
    PLANT_PARAM_NAMES,
    RESET_SOURCES,
    TASK_KEYS,
    WIRE_OBSERVATIONS,
    EndedEnvError,
    NonFiniteError,
    RpcClient,
    RpcStreamError,
)
from ._gym_errors import ClosedRemoteError, reset_mask_arg
from ._options import flag_option, reset_info_keys_option, step_info_keys_option
from ._outputs import (
    OBS,
    STEPPED,
    TERMINATED,
    TRUNCATED,
    buffers_read,
    merge_reset_infos,
    reset_options,
    results,
    vector_step_infos,
)
from ._task import OUTPUT_KEYS, check_finite_config, spec_property, unexpected_kwarg
from .envs import _vector_seed, _vector_seeds, autoreset_rows_zeroed, float_actions, seeding_kept
from .vector import autoreset_mode_arg

__all__ = ["RemoteError", "RemoteVectorEnv", "make_vec"]

# the outputs' numpy dtypes and widths, buffers and queries apart (src/batch/fields.rs)
_DTYPE = {(f["name"], f["query"]): np.dtype(f["dtype"]) for f in FIELDS}
_WIDTH = {(f["name"], f["query"]): f["width"] for f in FIELDS}
#: Every observation of the server (``WIRE_OBSERVATIONS``, from the field table); ``_wanted``
#: picks those a client reads.
_NEEDED = frozenset(o[1] for o in WIRE_OBSERVATIONS)


def _wanted(same_step: bool, episode_statistics: bool, step_keys: tuple[str, ...], reset_keys: tuple[str, ...]):
    """The wire observations the client reads (rows of ``WIRE_OBSERVATIONS``, in its order):
    the buffers its results and infos read (``_outputs.buffers_read``: the ended episodes'
    observations only under SAME_STEP, the episode statistics only with ``episode_statistics``,
    of the step infos only ``step_keys``', a reward term's column only if it is one of them) and
    the queries of its reset infos ``reset_keys``."""
    read = buffers_read(same_step, episode_statistics, step_keys)
    columns = {(field, column) for key, field, column in INFO_SOURCES if key in step_keys and column is not None}
    queries = {name for key, name in RESET_SOURCES if key in reset_keys}

    def reads(field: str, query: bool, column: int | None) -> bool:
        return field in queries if query else field in read and (column is None or (field, column) in columns)

    return [o for o in WIRE_OBSERVATIONS if reads(o[3], o[4], o[5])]


@functools.cache
def _protocol() -> tuple[Any, dict[str, str]]:
    """dm_env_rpc's messages (the ``remote`` extra, imported on first use) and, by a request
    message's name, its field of ``EnvironmentRequest``'s payload."""
    from dm_env_rpc.v1 import dm_env_rpc_pb2  # type: ignore[import-untyped]

    payload = dm_env_rpc_pb2.EnvironmentRequest.DESCRIPTOR.oneofs_by_name["payload"].fields
    return dm_env_rpc_pb2, {f.message_type.name: f.name for f in payload}


#: gRPC's status codes by number (the in-band errors' ``google.rpc.Status`` and the stream's).
_STATUS_NAMES = dict(
    enumerate(
        "OK CANCELLED UNKNOWN INVALID_ARGUMENT DEADLINE_EXCEEDED NOT_FOUND ALREADY_EXISTS PERMISSION_DENIED "
        "RESOURCE_EXHAUSTED FAILED_PRECONDITION ABORTED OUT_OF_RANGE UNIMPLEMENTED INTERNAL UNAVAILABLE "
        "DATA_LOSS UNAUTHENTICATED".split()
    )
)


class RemoteError(RuntimeError):
    """The server answered a request with an error status: ``code`` (a ``grpc.StatusCode``
    name such as ``"INVALID_ARGUMENT"``) and the server's message."""

    def __init__(self, code: str, message: str):
        super().__init__(f"{code}: {message}")
        self.code = code
        self.message = message


def _pem(tls_ca: str | bytes | os.PathLike) -> bytes:
    """The PEM bytes of ``tls_ca``: PEM text or bytes as they are, else a file's contents."""
    if isinstance(tls_ca, bytes):
        pem = tls_ca
    elif isinstance(tls_ca, str) and "-----BEGIN" in tls_ca:
        pem = tls_ca.encode()
    elif isinstance(tls_ca, (str, os.PathLike)):
        try:
            with open(tls_ca, "rb") as f:
                pem = f.read()
        except OSError as e:
            raise ValueError(f"tls_ca: cannot read {os.fspath(tls_ca)!r}: {e.strerror}") from None
    else:
        raise TypeError(f"tls_ca must be a path or PEM text/bytes, got {type(tls_ca).__name__}")
    if b"-----BEGIN CERTIFICATE-----" not in pem:
        raise ValueError("tls_ca: no PEM certificate (-----BEGIN CERTIFICATE-----) in it")
    return pem


def _setting(name: str, value: Any):
    """An env kwarg as a protocol tensor: scalars and strings as they are, dicts (and specs) as
    JSON text, number lists as arrays."""
    from dm_env_rpc.v1 import tensor_utils  # type: ignore[import-untyped]

    if hasattr(value, "to_json") and callable(value.to_json):  # RandomizationSpec
        value = value.to_json()
    if isinstance(value, Mapping):
        value = json.dumps(dict(value))
    if isinstance(value, (list, tuple)) and not all(
        isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in value
    ):
        value = json.dumps(list(value))
    if isinstance(value, (bool, np.bool_)):
        return tensor_utils.pack_tensor(bool(value))
    if isinstance(value, (int, np.integer)):
        v = int(value)
        if not -(2**63) <= v < 2**64:
            raise ValueError(f"env argument {name!r}: {v} is outside the 64-bit integers the server takes")
        return tensor_utils.pack_tensor(np.uint64(v) if v >= 2**63 else np.int64(v))
    if isinstance(value, (float, np.floating)):
        return tensor_utils.pack_tensor(np.float64(value))
    if isinstance(value, str):
        return tensor_utils.pack_tensor(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return tensor_utils.pack_tensor(np.asarray(value, dtype=np.float64))
    raise TypeError(f"env argument {name!r}: cannot send a {type(value).__name__} to the server")


# the arguments the remote env takes itself, and its output options (the rest configure the task)
_OWN_KEYS: tuple[str, ...] = ("address", "env_id", "num_envs", "token", "autoreset_mode", "copy", "timeout")
_OWN_KEYS += ("tls_ca", "tls_server_name", *OUTPUT_KEYS)


class RemoteVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` envs of ``env_id`` in a world of the server at ``address`` (``HOST:PORT``)."""

    # the output options, checked whenever they are assigned (`_options`) and assembled here,
    # from the server's observations; the observations requested follow them (`_outputs_changed`)
    info_plant = flag_option("info_plant")
    episode_statistics = flag_option("episode_statistics")
    reset_info_keys = reset_info_keys_option()
    step_info_keys = step_info_keys_option(bits=False)

    def __init__(
        self,
        address: str,
        env_id: str,
        num_envs: int = 1,
        token: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        copy: bool = True,
        timeout: float | None = 10.0,
        tls_ca: str | bytes | os.PathLike | None = None,
        tls_server_name: str | None = None,
        **env_kwargs: Any,
    ):
        make_late_attributes(self)  # (every attribute is made here: `_attributes`)
        dm_env_rpc_pb2 = _protocol()[0]
        self._conn: RpcClient | None = None
        if env_kwargs.get("max_episode_steps") == -1:
            env_kwargs.pop("max_episode_steps")
        for unsupported in ("render_mode", "num_threads", "kernel", "batch_size"):  # (the in-process env's)
            if env_kwargs.get(unsupported) is not None:
                raise ValueError(f"{unsupported} is not available for a remote vector env")
            env_kwargs.pop(unsupported, None)
        unknown = sorted(set(env_kwargs) - {*TASK_KEYS, *OUTPUT_KEYS, "randomization", "config"})
        if unknown:  # (as the in-process env's TypeError: `seed=` is refused, not sent as the world's)
            raise unexpected_kwarg(unknown, type(self).__name__, _OWN_KEYS)
        check_finite_config(env_kwargs)  # (as in process: before the server's JSON reader sees it)
        self.info_plant = env_kwargs.pop("info_plant", False)
        self._check_options()  # (before connecting; `_outputs_changed` once connected)
        self.episode_statistics = env_kwargs.pop("episode_statistics", True)
        self.reset_info_keys = env_kwargs.pop("reset_info_keys", None)
        self.step_info_keys = env_kwargs.pop("step_info_keys", None)
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
        mode = autoreset_mode_arg(autoreset_mode)
        if tls_server_name is not None and tls_ca is None:
            raise ValueError("tls_server_name needs tls_ca (a TLS connection)")
        pem = None if tls_ca is None else _pem(tls_ca)
        try:
            self._conn = RpcClient(address, token, pem, tls_server_name, None if timeout is None else float(timeout))
        except ConnectionError as e:
            hint = (
                " over TLS (is it started with --tls-cert/--tls-key, and is its certificate signed by tls_ca for this host?)"
                if tls_ca is not None
                else ""
            )
            raise ConnectionError(f"no gimbal-gym server answered at {address} within {timeout} s{hint}: {e}") from None

        # An env still open when the interpreter exits is closed by atexit, while the interpreter
        # still runs the calls that leave and destroy its world (a finalizer at shutdown may not
        # run; the server frees the world with the stream anyway). The weak reference keeps the
        # env collectable.
        ref = weakref.ref(self)

        def close_at_exit() -> None:
            env = ref()
            if env is not None:
                env.close()

        self._atexit: Callable[[], None] | None = close_at_exit
        atexit.register(close_at_exit)
        self._world: str | None = None
        settings = {
            "env_id": env_id,
            "num_envs": int(num_envs),
            "autoreset_mode": {
                AutoresetMode.NEXT_STEP: "next_step",
                AutoresetMode.SAME_STEP: "same_step",
                AutoresetMode.DISABLED: "disabled",
            }[mode],
            **{k: v for k, v in env_kwargs.items() if v is not None},
        }
        try:
            packed = {k: _setting(k, v) for k, v in settings.items()}
            self._world = self._send(dm_env_rpc_pb2.CreateWorldRequest(settings=packed)).world_name
            specs = self._send(dm_env_rpc_pb2.JoinWorldRequest(world_name=self._world)).specs
        except BaseException:
            self.close()
            raise
        self._uids = {spec.name: uid for uid, spec in specs.observations.items()}
        missing = [o[1] for o in WIRE_OBSERVATIONS if o[1] not in self._uids]
        if missing:
            self.close()
            raise ConnectionError(
                f"the server at {address} has no observation {missing[0]!r}: it runs another version of gimbal-gym"
            )
        # the rows each observation carries (a variable first dimension for the rows of some
        # envs) must be the client's: a server of another version may send them otherwise
        for _, name, _, _, _, _, rows in WIRE_OBSERVATIONS:
            first = list(specs.observations[self._uids[name]].shape)[:1]
            if (first == [-1]) != (rows != "all"):
                self.close()
                raise ConnectionError(
                    f"the server at {address} sends observation {name!r} with shape {list(specs.observations[self._uids[name]].shape)}, "
                    f"where this client reads {'the rows of some envs' if rows != 'all' else 'every env'}: "
                    "it runs another version of gimbal-gym"
                )
        self._action_uid = next(iter(specs.actions))
        obs_name = next(o[1] for o in WIRE_OBSERVATIONS if o[3] == OBS and not o[4])
        d = int(specs.observations[self._uids[obs_name]].shape[1])
        self.address = address
        self.env_id = env_id
        self.num_envs = int(num_envs)
        self.copy = copy
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(d,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeded = np.zeros(self.num_envs, dtype=bool)
        self._reset_once = False
        # the envs never reset, or ended and not reset since: NEXT_STEP's next step resets them
        # (their actions ignored: batch/actions.rs), DISABLED's refuses to step them
        self._resets_next = np.ones(self.num_envs, dtype=bool)
        # the last call's answer (`_unpack`): its outputs, buffers and queries apart (by the field
        # table's names), and the envs whose episode ended with the rows sent for them alone
        self._answer: tuple[dict[tuple[str, bool], np.ndarray], Any, dict[tuple[str, bool], np.ndarray]] = (
            {},
            None,
            {},
        )
        # what the client reads (`_outputs_changed`): the rows of WIRE_OBSERVATIONS and their uids
        self._reads: tuple[list[tuple[Any, ...]], list[int]] = ([], [])
        self._outputs_changed()
        self._built = True  # (an output option assigned from now on goes through `_outputs_changed`)

    def _check_options(self) -> None:
        """Refuse ``info_plant=True``: the plant and reference dicts stay on the server."""
        if self.info_plant:
            raise ValueError(
                "info_plant=True is not available for a remote vector env: the plant and reference dicts stay on the server"
            )

    def _outputs_changed(self) -> None:
        """:meth:`_check_options`, then request from now on only what the client reads
        (:func:`_wanted`)."""
        self._check_options()
        same_step = self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        wanted = _wanted(same_step, self.episode_statistics, self.step_info_keys, self.reset_info_keys)
        self._reads = (wanted, sorted(self._uids[o[1]] for o in wanted))

    #: The names of the ``plant_params`` columns (docs/OUTPUTS.md: their units and meanings).
    plant_param_names = PLANT_PARAM_NAMES

    # ---- protocol --------------------------------------------------------------------------
    def _send(self, request):
        """Send ``request`` (a ``...Request`` message) and return the payload of its answer;
        an in-band error raises :class:`RemoteError` and the stream goes on, an ended stream
        (a wrong token, the server stopped) raises it and closes the env's connection."""
        pb, request_field = _protocol()
        envelope = pb.EnvironmentRequest()
        getattr(envelope, request_field[request.DESCRIPTOR.name]).CopyFrom(request)
        return self._call(envelope)

    def _call(self, envelope):
        """The payload of the answer to ``envelope`` (an ``EnvironmentRequest``)."""
        conn = self._open()
        return self._payload(self._stream(conn.call, envelope.SerializeToString()))

    def _open(self) -> RpcClient:
        if self._conn is None or self._conn.closed:
            raise ClosedRemoteError(
                "the remote vector env is closed (by close(), an ended stream or an interrupted call): make a new one"
            )
        return self._conn

    @staticmethod
    def _stream(call: Callable[..., Any], *args: Any) -> Any:
        """``call(*args)`` on the connection, an ended stream (a wrong token, the server
        stopped) as a :class:`RemoteError`."""
        try:
            return call(*args)
        except RpcStreamError as e:
            code = "UNKNOWN" if e.code is None else _STATUS_NAMES.get(e.code, str(e.code))
            raise RemoteError(code, e.details) from None

    def _payload(self, raw: bytes):
        """The payload of ``raw`` (a serialized ``EnvironmentResponse``); an in-band error
        raises :class:`RemoteError`, and the stream goes on."""
        response = _protocol()[0].EnvironmentResponse.FromString(raw)
        kind = response.WhichOneof("payload")
        if kind is None:
            raise RemoteError("DATA_LOSS", "the server sent an answer without a payload")
        payload = getattr(response, kind)
        if payload.DESCRIPTOR.full_name == "google.rpc.Status":  # the protocol's error payload
            raise RemoteError(_STATUS_NAMES.get(payload.code, str(payload.code)), payload.message)
        return payload

    def _step_call(self, actions: np.ndarray | None) -> int:
        """Step (``actions`` ``None``: observe; else a NaN or inf refused, as in process, and
        the rest clipped to the action space, ``[-1, 1]``), the answer's observations read in
        Rust (``RpcClient.step``), as :meth:`_unpack` reads them."""
        got = self._stream(self._open().step, self._action_uid, actions, self._reads[1], 1.0)
        if isinstance(got, bytes):  # not a step: an in-band error (raised here), or a wrong answer
            kind = type(self._payload(got)).__name__
            raise RemoteError("DATA_LOSS", f"the server answered a step with a {kind}")
        return self._unpack(*got)

    def _observe(self) -> int:
        return self._step_call(None)

    def _unpack(self, state: int, arrays: dict[int, np.ndarray]) -> int:
        """Observations ``arrays`` (by uid, new arrays of the tensors' dtypes and shapes) as the
        outputs they carry (a column of an output for the reward terms; int64 for the episode
        keys' UINT64s, their bits). The episode statistics come as the rows of the envs whose
        episode ended (they stepped, and terminated or truncated), and are put back in whole
        buffers, zero in the other rows, as the in-process env's."""
        out: dict[tuple[str, bool], np.ndarray] = {}
        n = self.num_envs
        ended_rows: list[tuple[tuple[str, bool], np.ndarray]] = []
        for _, name, _, field, query, column, rows in self._reads[0]:
            a = arrays.get(self._uids[name])
            if a is None:
                raise RemoteError("DATA_LOSS", f"the server's step answer has no observation {name!r}")
            key = (field, query)
            if a.dtype != _DTYPE[key]:
                a = a.view(_DTYPE[key])
            if rows == "ended":
                ended_rows.append((key, a))
                continue
            if rows == "all" and len(a) != n:
                raise RemoteError("DATA_LOSS", f"the server sent {name} for {len(a)} envs, expected {n}")
            if column is None:
                out[key] = a
            else:
                out.setdefault(key, np.empty((n, _WIDTH[key]), dtype=_DTYPE[key]))[:, column] = a
        ended = None
        if ended_rows:
            ended = out[(STEPPED, False)] & (out[(TERMINATED, False)] | out[(TRUNCATED, False)])
            count = int(np.count_nonzero(ended))
            for key, a in ended_rows:
                if len(a) != count:
                    raise RemoteError(
                        "DATA_LOSS", f"the server sent {key[0]} for {len(a)} envs, expected the {count} that ended"
                    )
        # the whole buffers of the ended rows are built when read: the infos read them only at a
        # step that ended some episode, and most steps end none
        self._answer = (out, ended, dict(ended_rows))
        return state

    def _get(self, field: str) -> np.ndarray:
        key = (field, False)
        out, ended, rows = self._answer
        got = out.get(key)
        if got is None:
            a = rows[key]  # (a KeyError, as for any buffer not requested)
            got = np.zeros((self.num_envs, *a.shape[1:]), dtype=a.dtype)
            got[ended] = a
            out[key] = got
        return got

    def _query(self, name: str, ids: np.ndarray) -> np.ndarray:
        """Query ``name``'s rows of the envs ``ids``: the server sends every env's row, or those
        of the envs its last call reset, which are ``ids`` (the same rule on both sides)."""
        rows = self._answer[0][(name, True)]
        every = next(o[6] for o in WIRE_OBSERVATIONS if o[3] == name and o[4]) == "all"
        if every:
            return rows[ids]
        if len(rows) != len(ids):
            raise RemoteError("DATA_LOSS", f"the server sent {name} for {len(rows)} envs, expected {len(ids)}")
        return rows

    # ---- gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        with seeding_kept(self) as taken:  # (a refused reset leaves the seeding as it was)
            return self._reset(seed, options, taken)

    def _reset(self, seed: int | list[int | None] | None, options: dict[str, Any] | None, taken: Callable[[], None]):
        from dm_env_rpc.v1 import tensor_utils

        n = self.num_envs
        settings: dict[str, Any] = {}
        mask = reset_mask_arg(options, n)
        if mask is not None:
            settings["reset_mask"] = tensor_utils.pack_tensor(mask)
        which = np.ones(n, dtype=bool) if mask is None else mask
        # the outputs a reset sets (plant_params, NaN: as sampled), checked by the server's core;
        # the rows of envs not reset are sent as NaN: the in-process env does not read them
        for name, v in reset_options(options, n).items():
            settings[name] = tensor_utils.pack_tensor(v if mask is None else np.where(mask[:, None], v, np.nan))
        # never an empty Reset: the server keeps a world that has not moved since its seeded
        # reset at that episode (the protocol's rule), where gymnasium's reset() moves on
        settings.setdefault("reset_mask", tensor_utils.pack_tensor(which))
        # as gimbal_gym.vector: an unseeded sub-env draws a random seed (here, on the client)
        seed = _vector_seed(self, seed, self._seeded[which])  # (a list: given, or only some were seeded)
        if isinstance(seed, list):
            seeds = _vector_seeds(seed, which, self._seeded)
            given = np.array([s is not None for s in seeds])
            settings["seeds"] = tensor_utils.pack_tensor(np.array([s or 0 for s in seeds], dtype=np.uint64))
            settings["seeds_mask"] = tensor_utils.pack_tensor(given)
        elif seed is not None:
            settings["seed"] = tensor_utils.pack_tensor(np.uint64(seed))
            given = np.ones(n, dtype=bool)
        else:
            given = np.zeros(n, dtype=bool)
        self._send(_protocol()[0].ResetRequest(settings=settings))
        taken()
        self._seeded |= which & given
        self._reset_once = True
        self._resets_next[which] = False
        self._observe()
        obs = self._get(OBS)
        return (obs.copy() if self.copy else obs), self._reset_infos({}, which)

    def step(self, actions):
        a = float_actions(actions)
        n = self.num_envs
        if a.shape != (n, 2):
            raise ValueError(f"actions must have shape ({n}, 2), got {a.shape}")
        if not self._reset_once:
            raise gym.error.ResetNeeded("the vector env has not been reset: call reset() before step()")
        mode = self.metadata["autoreset_mode"]
        if mode == AutoresetMode.DISABLED and self._resets_next.any():  # (ended, not reset since)
            # refused as in process; the server would start a new sequence when all have ended
            err = EndedEnvError(
                f"step: env {int(np.argmax(self._resets_next))} has ended: reset it "
                "(reset(options={'reset_mask': ...})) before stepping"
            )
            err.field = "reset_mask"  # type: ignore[attr-defined]
            raise err
        try:
            self._step_call(a)  # (NaN and inf refused, the rest clipped to the action space: RpcClient.step)
        except NonFiniteError:  # (nothing was sent) unless all are in rows the step resets
            zeroed = autoreset_rows_zeroed(a, None if mode == AutoresetMode.DISABLED else self._resets_next)
            if zeroed is None:
                raise
            self._step_call(zeroed)
        ended = self._get(STEPPED) & (self._get(TERMINATED) | self._get(TRUNCATED))
        self._resets_next = np.zeros(n, dtype=bool) if mode == AutoresetMode.SAME_STEP else ended
        same_step = mode == AutoresetMode.SAME_STEP
        # copy=False: the answer's arrays are new at every call (RpcClient.step), so the infos
        # take them as they are instead of copying each again
        infos = vector_step_infos(
            self._get, n, same_step, self._reset_infos, self.episode_statistics, self.step_info_keys, copy=False
        )
        return (*results(self._get), infos)

    def _reset_infos(self, infos: dict[str, Any], which: np.ndarray) -> dict[str, Any]:
        """As the native vector env's numeric reset infos: rows ``which`` of each reset info
        (``episode_key``, int64; ``plant_params``) become the new episodes', its mask the union."""
        return merge_reset_infos(infos, self._query, which, self.reset_info_keys)

    spec = spec_property("gym.make_vec")  # type: ignore[assignment]

    @property
    def autoreset_mode(self) -> AutoresetMode:
        """The autoreset mode (as ``metadata["autoreset_mode"]``)."""
        return self.metadata["autoreset_mode"]

    def __len__(self) -> int:
        """The number of sub-envs."""
        return self.num_envs

    def close_extras(self, **kwargs: Any) -> None:
        hook = getattr(self, "_atexit", None)
        if hook is not None:
            atexit.unregister(hook)
            self._atexit = None
        conn, self._conn = getattr(self, "_conn", None), None
        if conn is not None:
            try:
                # at interpreter shutdown just end the stream: the server frees the world with it
                if self._world is not None and not conn.closed and not sys.is_finalizing():
                    self._conn = conn
                    self._send(_protocol()[0].LeaveWorldRequest())
                    self._send(_protocol()[0].DestroyWorldRequest(world_name=self._world))
            except Exception:  # the server is gone: it freed the world with the stream
                pass
            finally:
                self._conn = None
            conn.close()

    def close(self, **kwargs: Any) -> None:
        if getattr(self, "closed", False):
            return
        self.close_extras(**kwargs)
        self.closed = True

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def make_vec(
    address: str,
    env_id: str,
    num_envs: int,
    token: str | None = None,
    tls_ca: str | bytes | os.PathLike | None = None,
    **env_kwargs: Any,
) -> RemoteVectorEnv:
    """A :class:`RemoteVectorEnv`: ``num_envs`` envs of ``env_id`` (e.g.
    ``"gimbal_gym/Compensation-v0"``) on the server at ``address``; ``token`` if it needs one;
    ``tls_ca`` (a PEM path or text) to connect over TLS; ``env_kwargs`` as for
    ``gymnasium.make_vec`` (``autoreset_mode``, ``randomization``, ``episode_steps``, ...)."""
    return RemoteVectorEnv(address, env_id, num_envs, token=token, tls_ca=tls_ca, **env_kwargs)
