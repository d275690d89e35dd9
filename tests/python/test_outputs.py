"""The field table is the one source of the envs' outputs (src/batch/fields.rs, docs/OUTPUTS.md):
the Batch's arrays, the single and vector envs' infos, the server's observation specs and UIDs and
the docs' tables all follow from it, and nothing else names an output. An output added in one
place only fails here (or in the Rust tests of the table, or the stubs' check)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import gimbal_gym  # noqa: F401
import gymnasium as gym
import numpy as np
import pytest
from conftest import load_script
from gimbal_gym import _core
from gimbal_gym._task import task_config

ROOT = Path(__file__).resolve().parents[2]
ENV = "gimbal_gym/Compensation-v0"
BUFFERS = [f for f in _core.FIELDS if not f["query"]]
QUERIES = [f for f in _core.FIELDS if f["query"]]
# every name an output has: its field's, its step info keys, its wire name, its episode key (but
# gymnasium's one-letter r, l, t)
NAMES = (
    {f["name"] for f in _core.FIELDS}
    | set(_core.INFO_KEYS)
    | {o[1] for o in _core.WIRE_OBSERVATIONS}
    | {k for k, _ in _core.EPISODE_SOURCES if len(k) > 1}
    | {k for k, _ in _core.RESET_SOURCES}
)


def _outputs_doc():
    return load_script("outputs_doc.py")


def test_the_docs_tables_are_current():
    doc = _outputs_doc()
    stale = doc.stale()
    assert not stale, f"{[str(p.relative_to(ROOT)) for p in stale]}: run python scripts/outputs_doc.py"
    text = (ROOT / "docs" / "OUTPUTS.md").read_text() + (ROOT / "docs" / "SERVER.md").read_text()
    for name in NAMES | {k for k, _ in _core.EPISODE_SOURCES}:
        assert f"`{name}`" in text, f"{name} is not in the docs' tables"
    for name in _core.PLANT_PARAM_NAMES:
        assert f"| `{name}` |" in text


def _python_literals(path: Path) -> set[str]:
    """The string constants of a module's code (not its docstrings)."""
    tree = ast.parse(path.read_text())
    docs = {
        id(n.body[0].value)
        for n in ast.walk(tree)
        if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
        and n.body
        and isinstance(n.body[0], ast.Expr)
        and isinstance(n.body[0].value, ast.Constant)
    }
    return {
        n.value
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs
    }


def _rust_literals(path: Path) -> set[str]:
    """The string literals of a Rust file's code (not its comments)."""
    code = "\n".join(line for line in path.read_text().splitlines() if not line.lstrip().startswith("//"))
    return set(re.findall(r'"((?:[^"\\]|\\.)*)"', code))


@pytest.mark.parametrize(
    "path",
    ["envs/gimbal_gym/vector.py", "envs/gimbal_gym/remote.py", "envs/gimbal_gym/_outputs.py"]
    + sorted(str(p.relative_to(ROOT)) for p in (ROOT / "src" / "server").rglob("*.rs")),
)
def test_no_output_is_named_by_hand(path):
    """The vector env, the remote env, the info assembly and the server read every output's name
    from the table: none of them writes one."""
    p = ROOT / path
    literals = _python_literals(p) if p.suffix == ".py" else _rust_literals(p)
    # gymnasium's own keys of the autoreset (which happen to be a field's name)
    allowed = {"final_obs", "_final_obs", "final_info", "_final_info"} if p.name == "_outputs.py" else set()
    assert not (literals & NAMES) - allowed, f"{path} names outputs by hand: {sorted((literals & NAMES) - allowed)}"


def test_the_batch_and_the_infos_follow_the_table():
    b = _core.Batch(task_config("compensation", episode_steps=3), 2)
    for f in BUFFERS:
        a = getattr(b, f["name"])
        assert a.dtype == np.dtype(f["dtype"]) and a.shape[1:] == (
            () if f["width"] == 1 else (f["width"] or b.obs_dim,)
        )
    for q in QUERIES:
        b.reset(0)
        a = b.query(q["name"])
        assert a.dtype == np.dtype(q["dtype"]) and a.shape == (2, q["width"])
    # the vector env: its step, episode and reset infos are the table's
    env = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point", episode_steps=3)
    _, info = env.reset(seed=0)
    assert [k for k in info if not k.startswith("_")] == [k for k, _ in _core.RESET_SOURCES]
    seen = set()
    for _ in range(4):
        info = env.step(np.zeros((2, 2)))[4]
        seen |= set(info)
        if _core.EPISODE_INFO in info:
            assert list(info[_core.EPISODE_INFO]) == [k for k, _ in _core.EPISODE_SOURCES]
    table = set(_core.INFO_KEYS) | {k for k, _ in _core.RESET_SOURCES} | {_core.EPISODE_INFO}
    assert {k for k in seen if not k.startswith("_")} == table
    # the single env: every step info, and the episode's at its end
    single = gym.make(ENV, episode_steps=2)
    single.reset(seed=0)
    info = single.step(np.zeros(2, np.float32))[4]
    assert list(info) == list(_core.INFO_KEYS)
    info = single.step(np.zeros(2, np.float32))[4]
    assert list(info) == [*_core.INFO_KEYS, _core.EPISODE_INFO]


def test_the_server_specs_are_the_tables():
    pytest.importorskip("grpc")
    pytest.importorskip("dm_env_rpc")
    from dm_env_rpc.v1 import connection, dm_env_adaptor, dm_env_rpc_pb2, tensor_utils
    from grpc import channel_ready_future, insecure_channel

    types = {"float32": np.float32, "float64": np.float64, "bool": np.bool_, "int64": np.int64, "uint64": np.uint64}
    server = _core.Server("127.0.0.1", 0, max_worlds=1, max_envs=8)
    try:
        channel = insecure_channel(server.address)
        channel_ready_future(channel).result(timeout=10)
        conn = connection.Connection(channel)
        world = dm_env_adaptor.create_world(conn, {"env_id": ENV, "num_envs": 3, "seed": 1})
        specs = conn.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=world)).specs
        uids = [o[0] for o in _core.WIRE_OBSERVATIONS]
        assert sorted(specs.observations) == uids == list(range(1, len(uids) + 1))
        assert _core.SERVER_OBSERVATIONS == [(o[0], o[1]) for o in _core.WIRE_OBSERVATIONS]
        fields = {(f["name"], f["query"]): f for f in _core.FIELDS}
        for uid, name, dtype, field, query, column, rows in _core.WIRE_OBSERVATIONS:
            s = specs.observations[uid]
            f = fields[(field, query)]
            assert s.name == name
            assert tensor_utils.data_type_to_np_type(s.dtype) == types[dtype], name
            w = f["width"] or 16  # (Compensation's observation size)
            # every env's rows, or a variable number of them (those a call reset or ended)
            first = 3 if rows == "all" else -1
            want = [first] if w == 1 or column is not None else [first, w]
            assert list(s.shape) == want, name
        conn.close()
        channel.close()
    finally:
        server.stop()
