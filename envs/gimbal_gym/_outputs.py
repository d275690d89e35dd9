"""The envs' results and infos, assembled once from the field table (``src/batch/fields.rs``,
exported as ``_core.FIELDS`` and the tables derived from it), for the native vector env (its
steps with masks and its ``recv``; its common step is built in Rust from the same table), the
remote vector env (from the server's observations, which the same table names) and the reset
infos of the single, vector and remote envs. No output is named here: the step results are
found by their roles, the infos by the table's keys.

The accessors the envs pass:

- ``get(field)``: the rows of output buffer ``field`` of the last call (a numpy array);
- ``query(name, ids)``: the rows of query ``name`` (a reset info) for the envs ``ids`` (int64),
  in their order.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ._core import (
    EPISODE_INFO,
    EPISODE_SOURCES,
    FIELDS,
    INFO_SOURCES,
    RESET_OPTIONS,
    RESET_SOURCES,
    RESULT_FIELDS,
)

Get = Callable[[str], np.ndarray]
Query = Callable[[str, np.ndarray], np.ndarray]

# the fields of the step's results (gymnasium's order) and of the autoreset's bookkeeping, by
# their roles' positions in the table's RESULT_FIELDS
(_, OBS), (_, REWARD), (_, TERMINATED), (_, TRUNCATED), (_, STEPPED), (_, HAS_FINAL), (_, FINAL_OBS) = RESULT_FIELDS
_WIDTH = {f["name"]: f["width"] for f in FIELDS if f["query"]}


def object_rows(rows: np.ndarray, which: np.ndarray) -> np.ndarray:
    """An object array of ``len(which)`` entries: where ``which`` is true the next row of
    ``rows`` (a new array; the entries are views of one copy), None elsewhere, as SyncVectorEnv's
    ``final_obs``. One numpy call instead of one per row."""
    out = np.full(len(which), None, dtype=object)
    idx = np.flatnonzero(which)
    if len(idx):
        # (the trailing None keeps numpy from stacking the rows into a 2-D array)
        out[idx] = np.array([*rows[idx], None], dtype=object)[:-1]
    return out


def results(get: Get) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(obs, reward, terminated, truncated)`` of the last call (the arrays ``get`` gives)."""
    return get(OBS), get(REWARD), get(TERMINATED), get(TRUNCATED)


#: The keys of the step infos, in the table's order (every one by default).
STEP_INFO_KEYS: tuple[str, ...] = tuple(key for key, _, _ in INFO_SOURCES)


def step_infos(
    get: Get, mask: np.ndarray, full: bool, keys: tuple[str, ...] = STEP_INFO_KEYS, copy: bool = True
) -> dict[str, Any]:
    """The step infos ``keys`` of the envs in ``mask`` (``full``: all of them), copied and zero
    elsewhere, as SyncVectorEnv builds them; one mask array shared by every key. ``copy=False``:
    the arrays ``get`` gives are the caller's (a ``recv`` into new arrays), and where every env
    is in ``mask`` they are returned as they are (a masked info is a zeroed copy either way, and
    a reward term's column a contiguous copy)."""
    infos: dict[str, Any] = {}
    if not keys or (not full and np.count_nonzero(mask) == 0):
        return infos
    others = None if full else ~mask
    shared = mask.copy()  # one mask array for every key (read-only by convention)
    for key, field, column in INFO_SOURCES:
        if key not in keys:
            continue
        v = get(field)
        if column is not None:
            v = v[:, column].copy()
        elif copy or others is not None:
            v = v.copy()
        if others is not None:
            v[others] = 0
        infos[key] = v
        infos["_" + key] = shared
    return infos


def add_episode(infos: dict[str, Any], get: Get, stepped: np.ndarray) -> dict[str, Any]:
    """``infos`` with ``info["episode"]`` (gymnasium's RecordEpisodeStatistics keys ``r``,
    ``l``, ``t`` and the control metrics; zero in the rows of envs whose episode did not end)
    and its mask ``_episode`` when a step ended some env's episode."""
    ended = stepped & (get(TERMINATED) | get(TRUNCATED))
    if np.count_nonzero(ended):
        infos[EPISODE_INFO] = {key: get(field).copy() for key, field in EPISODE_SOURCES}
        infos["_" + EPISODE_INFO] = ended
    return infos


def vector_step_infos(
    get: Get,
    n: int,
    same_step: bool,
    reset_infos: Callable[[dict[str, Any], np.ndarray], dict[str, Any]] | None,
    episode_statistics: bool,
    keys: tuple[str, ...] = STEP_INFO_KEYS,
    copy: bool = True,
) -> dict[str, Any]:
    """A vector env's step infos ``keys`` from the rows ``get`` gives (``n`` of them): as
    gymnasium's SyncVectorEnv, an env that autoresets in this step (NEXT_STEP: did not step;
    SAME_STEP: ended) reports its reset info (``reset_infos(infos, which)``; None: not at all);
    SAME_STEP puts the ended step's info in ``final_info``. Entries whose mask is False are
    zero. ``copy=False``: the arrays are the caller's (``step_infos``)."""
    stepped = get(STEPPED).copy()
    # (np.count_nonzero: far cheaper than .any()/.all() on small arrays)
    done = get(HAS_FINAL).copy() if same_step else np.zeros(n, dtype=bool)
    any_done = same_step and np.count_nonzero(done) > 0
    all_stepped = np.count_nonzero(stepped) == n
    infos = step_infos(get, stepped & ~done if any_done else stepped, all_stepped and not any_done, keys, copy)
    if any_done:
        infos["final_obs"] = object_rows(get(FINAL_OBS), done)
        infos["_final_obs"] = done.copy()
        infos["final_info"] = step_infos(get, done, False, keys)
        if episode_statistics:  # the ended step's infos, as SyncVectorEnv of single envs has them
            infos["final_info"] = add_episode(infos["final_info"], get, stepped)
        infos["_final_info"] = done.copy()
    if episode_statistics:  # and where RecordEpisodeStatistics puts them
        infos = add_episode(infos, get, stepped)
    if (any_done or not all_stepped) and reset_infos is not None:
        infos = reset_infos(infos, ~stepped | done)
    return infos


def merge_rows(infos: dict[str, Any], key: str, rows: np.ndarray, which: np.ndarray) -> dict[str, Any]:
    """Vector ``infos`` with rows ``which`` of ``key`` set to ``rows`` (one per env in
    ``which``, in env order), as SyncVectorEnv's ``_add_info`` merges the reset infos into the
    step infos: the rows the step infos gave stay, the mask is the union. New arrays: the step
    infos' masks may be one array shared by every key."""
    if key in infos:
        merged = infos[key].copy()
        mask = infos["_" + key] | which
    else:
        merged = np.zeros((len(which), *rows.shape[1:]), dtype=rows.dtype)
        mask = which.copy()
    merged[which] = rows
    infos[key] = merged
    infos["_" + key] = mask
    return infos


#: The keys of the reset infos, in the table's order (every one by default).
RESET_INFO_KEYS: tuple[str, ...] = tuple(key for key, _ in RESET_SOURCES)


def _chosen_keys(keys: Any, every: tuple[str, ...], argument: str, what: str) -> tuple[str, ...]:
    """The keys of ``every`` an env was asked for by its argument ``argument``: None for all of
    them, else a sequence of some of them (kept in ``every``'s order)."""
    if keys is None:
        return every
    if isinstance(keys, (str, bytes)) or not isinstance(keys, (Sequence, set, frozenset)):
        raise TypeError(f"{argument} must be None or a sequence of names, got {keys!r}")
    unknown = [k for k in keys if k not in every]
    if unknown:
        raise ValueError(f"{argument}: unknown {what} {unknown[0]!r}; the {what}s are {list(every)}")
    return tuple(k for k in every if k in keys)


def reset_info_keys(keys: Any) -> tuple[str, ...]:
    """The reset infos an env was asked to give (its ``reset_info_keys`` argument): None for every
    one of :data:`RESET_INFO_KEYS`, else a sequence of some of them (in the table's order). A
    client that needs every reset info key in every step's info (TorchRL's ``GymWrapper`` under
    SAME_STEP) keeps only the keys every step has."""
    return _chosen_keys(keys, RESET_INFO_KEYS, "reset_info_keys", "reset info")


def step_info_keys(keys: Any) -> tuple[str, ...]:
    """The step infos an env was asked to give (its ``step_info_keys`` argument): None for every
    one of :data:`STEP_INFO_KEYS`, else a sequence of some of them (in the table's order; ``()``:
    none). A training loop that reads only the observations and rewards keeps its infos small:
    a remote env then receives only what it gives (``gimbal_gym.remote``)."""
    return _chosen_keys(keys, STEP_INFO_KEYS, "step_info_keys", "step info")


def buffers_read(same_step: bool, episode_statistics: bool, keys: tuple[str, ...] = STEP_INFO_KEYS) -> frozenset[str]:
    """The output buffers a vector env's results and infos read (``results`` and
    ``vector_step_infos``): the results and ``stepped``, the ended episodes' observations under
    SAME_STEP, the episode statistics (``episode_statistics``) and the step infos ``keys``'
    sources. A ``recv`` copies out only these, and a remote env requests only these."""
    read = {OBS, REWARD, TERMINATED, TRUNCATED, STEPPED}
    if same_step:
        read |= {HAS_FINAL, FINAL_OBS}
    if episode_statistics:
        read |= {field for _, field in EPISODE_SOURCES}
    read |= {field for key, field, _ in INFO_SOURCES if key in keys}
    return frozenset(read)


def buffer_mask(read: frozenset[str]) -> int:
    """``read`` (buffer names) as the bit mask ``Batch.recv(fields=...)`` takes: a bit per
    buffer of ``FIELDS`` in its order (the queries apart)."""
    buffers = [f["name"] for f in FIELDS if not f["query"]]
    return sum(1 << k for k, name in enumerate(buffers) if name in read)


def info_key_bits(keys: tuple[str, ...]) -> int | None:
    """The step info ``keys`` as the bits ``Batch.step_vector``, ``all_stepped_results`` and
    ``step_single`` take: bit ``k`` for ``STEP_INFO_KEYS[k]``; None for every key. The infos
    they build hold those keys, and their masks, in the table's order; a field that no key
    names is not lent out, and the next step writes its array in place."""
    if all(key in keys for key in STEP_INFO_KEYS):
        return None
    return sum(1 << k for k, key in enumerate(STEP_INFO_KEYS) if key in keys)


def merge_reset_infos(
    infos: dict[str, Any], query: Query, which: np.ndarray, keys: tuple[str, ...] = RESET_INFO_KEYS
) -> dict[str, Any]:
    """``infos`` with the reset infos ``keys`` of the envs in ``which`` (the table's queries:
    their episode keys, their plant parameters), each env's rows queried once."""
    ids = np.flatnonzero(which).astype(np.int64)
    for key, name in RESET_SOURCES:
        if key in keys:
            infos = merge_rows(infos, key, query(name, ids), which)
    return infos


def single_reset_info(query: Query, i: int = 0, keys: tuple[str, ...] = RESET_INFO_KEYS) -> dict[str, Any]:
    """Env ``i``'s reset infos ``keys`` as the single env gives them: each query's row."""
    ids = np.array([i], dtype=np.int64)
    return {key: query(name, ids)[0] for key, name in RESET_SOURCES if key in keys}


def check_reset_option_names(options: Any, single: bool = False) -> None:
    """A TypeError unless ``options`` is a mapping (or None), and a ValueError naming each key
    that is no reset option of the env (a single env's: ``RESET_OPTIONS``; a vector env's also
    ``reset_mask``): a misspelt option would otherwise leave the reset as if it were not given.
    (gymnasium's ``SyncVectorEnv`` takes ``reset_mask`` out before it passes the options on.)"""
    if options is None:
        return
    if not isinstance(options, Mapping):
        raise TypeError(f"options must be a dict or None, got {type(options).__name__}")
    known = RESET_OPTIONS if single else ("reset_mask", *RESET_OPTIONS)
    unknown = sorted(repr(k) for k in options if k not in known)
    if unknown:
        names = ", ".join(repr(k) for k in known)
        raise ValueError(f"unknown reset option {', '.join(unknown)}: the options of this env are {names}")


def reset_options(options: Mapping[str, Any] | None, n: int, single: bool = False) -> dict[str, np.ndarray]:
    """The reset options that set outputs (``plant_params``), checked: float64 arrays of shape
    ``(n, k)`` (``(k,)`` broadcasts to every env; a single env takes ``(k,)``), NaN where the
    value is left as sampled. The values themselves are checked by the core, which names the env
    and the parameter."""
    out: dict[str, np.ndarray] = {}
    check_reset_option_names(options, single)
    if not options:
        return out
    for name in RESET_OPTIONS:
        if name not in options or options[name] is None:
            continue
        k = _WIDTH[name]
        try:
            v = np.asarray(options[name], dtype=np.float64)
        except (TypeError, ValueError):
            raise TypeError(f"options[{name!r}] must be an array of numbers (NaN: as sampled)") from None
        want = (k,) if single else (n, k)
        if v.shape == (k,):
            v = np.broadcast_to(v, (n, k))
        if v.shape != (n, k):
            raise ValueError(f"options[{name!r}] must have shape {want} (NaN: as sampled), got {v.shape}")
        out[name] = np.ascontiguousarray(v)
    return out


def stack_reset_options(per_env: Sequence[Mapping[str, Any] | None], n: int) -> dict[str, np.ndarray]:
    """Reset options given per env (SB3's ``set_options``: a dict per env) as one vector reset's:
    each option that sets outputs (``plant_params``) as the envs' rows stacked, NaN for an env
    that does not give it; a key that is no reset option is refused, as a single env refuses it."""
    out: dict[str, np.ndarray] = {}
    per_env = list(per_env) + [None] * (n - len(per_env))
    for o in per_env[:n]:
        check_reset_option_names(o, single=True)  # (each env's, as DummyVecEnv's envs check them)
    for name in RESET_OPTIONS:
        rows = [o.get(name) if o else None for o in per_env[:n]]
        if all(r is None for r in rows):
            continue
        k = _WIDTH[name]
        stacked = np.full((n, k), np.nan)
        for i, r in enumerate(rows):
            if r is not None:
                v = np.asarray(r, dtype=np.float64).reshape(-1)
                if v.shape != (k,):
                    raise ValueError(
                        f"options of env {i}: {name!r} must have {k} values (NaN: as sampled), got {v.size}"
                    )
                stacked[i] = v
        out[name] = stacked
    return out
