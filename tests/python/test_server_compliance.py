"""DeepMind's own dm_env_rpc compliance suites (`dm_env_rpc.v1.compliance`: CreateDestroyWorld,
JoinLeaveWorld, Reset, ResetWorld, Step) against the server, for each of the three tasks,
subclassed as dm_env_rpc's examples (examples/catch_test.py) do. The settings they need are
the ones docs/SERVER.md documents ("Compliance"): the required world settings `env_id` and
`num_envs`, invalid settings that no world accepts, the required action (uid 1, every step of a
sequence but its first), no join or reset requirements.
One server for the module; each test gets its own connection (so its worlds end with it)."""

from __future__ import annotations

import numpy as np
import pytest

grpc = pytest.importorskip("grpc")
pytest.importorskip("dm_env_rpc")
pytest.importorskip("absl")

import gimbal_gym  # noqa: E402,F401
from dm_env_rpc.v1 import compliance, dm_env_rpc_pb2, tensor_utils  # noqa: E402
from dm_env_rpc.v1 import connection as dm_connection  # noqa: E402
from gimbal_gym._core import Server  # noqa: E402

TASKS = ("Compensation", "Tracking", "Stabilization")
NUM_ENVS = 2  # Step's bound tests send one request per action element

_server: Server | None = None


def setUpModule():  # noqa: N802 (unittest's name)
    global _server
    _server = Server("127.0.0.1", 0, max_worlds=16, max_envs=256)


def tearDownModule():  # noqa: N802
    global _server
    if _server is not None:
        assert _server.world_count() == 0, "a compliance test left a world alive"
        _server.stop()
        _server = None


def required_settings(task: str) -> dict:
    """The settings a world needs: its env id and its number of envs."""
    return {
        "env_id": tensor_utils.pack_tensor(f"gimbal_gym/{task}-v0"),
        "num_envs": tensor_utils.pack_tensor(NUM_ENVS),
    }


# Settings every world refuses, whatever the required ones are (a required key would be
# overwritten by the suite, so these are the optional ones with bad values, and unknown keys).
INVALID_WORLD_SETTINGS = {
    "invalid_setting": tensor_utils.pack_tensor(123),
    "seed": tensor_utils.pack_tensor(-1),
    "autoreset_mode": tensor_utils.pack_tensor("sometimes"),
    "randomization": tensor_utils.pack_tensor("nonesuch"),
    "episode_steps": tensor_utils.pack_tensor(0),
    "action_scale": tensor_utils.pack_tensor(np.array([1.0, np.nan])),
}


class ServerConnection:
    """A connection to the module's server (as dm_env_rpc's examples' ServerConnection)."""

    def __init__(self):
        assert _server is not None
        self._channel = grpc.insecure_channel(_server.address)
        grpc.channel_ready_future(self._channel).result(timeout=10)
        self.connection = dm_connection.Connection(self._channel)

    def close(self):
        self.connection.close()
        self._channel.close()


class JoinedServerConnection(ServerConnection):
    """A connection joined to a new world of `task`."""

    def __init__(self, task: str):
        super().__init__()
        self.world_name = self.connection.send(
            dm_env_rpc_pb2.CreateWorldRequest(settings=required_settings(task))
        ).world_name
        self.specs = self.connection.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=self.world_name)).specs

    def close(self):
        try:
            leave_and_destroy(self.connection, self.world_name)
        finally:
            super().close()


def leave_and_destroy(connection, world_name: str) -> None:
    """Leave the world joined on `connection` (if any) and destroy `world_name`."""
    connection.send(dm_env_rpc_pb2.LeaveWorldRequest())
    connection.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world_name))


class _Connected:
    """A base of the suites: the connection of `self._server_connection`, for a world of `task`."""

    task = ""
    __test__ = False  # a base: the tasks' subclasses are the tests

    @property
    def connection(self):
        return self._server_connection.connection


class _Step(_Connected, compliance.Step):
    @property
    def specs(self):
        return self._server_connection.specs

    @property
    def required_actions(self):
        """Every step in a sequence needs the action (uid 1): here all zeros, broadcast."""
        return {1: tensor_utils.pack_tensor(np.zeros((NUM_ENVS, 2)), try_compress=True)}

    def setUp(self):
        super().setUp()
        self._server_connection = JoinedServerConnection(self.task)

    def tearDown(self):
        self._server_connection.close()
        super().tearDown()


class _CreateDestroyWorld(_Connected, compliance.CreateDestroyWorld):
    @property
    def required_world_settings(self):
        return required_settings(self.task)

    @property
    def invalid_world_settings(self):
        return INVALID_WORLD_SETTINGS

    @property
    def has_multiple_world_support(self):
        return True

    def setUp(self):
        self._server_connection = ServerConnection()
        super().setUp()

    def tearDown(self):
        super().tearDown()
        self._server_connection.close()


class _WorldTest(_Connected):
    """A connection and a world of `task` created on it, not joined."""

    @property
    def world_name(self):
        return self._world_name

    def setUp(self):
        self._server_connection = ServerConnection()
        request = dm_env_rpc_pb2.CreateWorldRequest(settings=required_settings(self.task))
        self._world_name = self.connection.send(request).world_name
        super().setUp()

    def tearDown(self):
        super().tearDown()
        try:
            leave_and_destroy(self.connection, self.world_name)
        finally:
            self._server_connection.close()


class _JoinLeaveWorld(_WorldTest, compliance.JoinLeaveWorld):
    @property
    def invalid_join_settings(self):
        return {"invalid_setting": tensor_utils.pack_tensor(123)}


class _Reset(_WorldTest, compliance.Reset):
    def join_world(self):
        return self.connection.send(dm_env_rpc_pb2.JoinWorldRequest(world_name=self.world_name)).specs


class _ResetWorld(_WorldTest, compliance.ResetWorld):
    pass


SUITES = {
    "Step": _Step,
    "CreateDestroyWorld": _CreateDestroyWorld,
    "JoinLeaveWorld": _JoinLeaveWorld,
    "Reset": _Reset,
    "ResetWorld": _ResetWorld,
}

# one test class per task and suite, e.g. StabilizationStepTest (pytest collects them by name)
for _task in TASKS:
    for _suite, _base in SUITES.items():
        _name = f"{_task}{_suite}Test"
        globals()[_name] = type(_name, (_base,), {"task": _task, "__test__": True, "__module__": __name__})
del _task, _suite, _base, _name
