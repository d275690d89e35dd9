"""TLS (rustls) on the server: `Server(tls_cert=, tls_key=)` / `gimbal-gym serve --tls-cert
--tls-key`, `gimbal_gym.remote.make_vec(..., tls_ca=PEM)` and the upstream client over
`grpc.secure_channel`; a plaintext client gets a clear error; a non-loopback bind needs TLS and a
token unless `insecure`. The certificates are made for the run (`gimbal_gym.bench.tls`: a CA and a server
certificate for 127.0.0.1 and localhost, with `cryptography`); nothing leaves loopback."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

grpc = pytest.importorskip("grpc")
pytest.importorskip("dm_env_rpc")
pytest.importorskip("cryptography.x509")

from dm_env_rpc.v1 import connection, dm_env_adaptor, dm_env_rpc_pb2  # noqa: E402
from gimbal_gym import remote, serve  # noqa: E402
from gimbal_gym._core import Server  # noqa: E402
from gimbal_gym.bench.tls import make_certificates  # noqa: E402

ENV = "gimbal_gym/Compensation-v0"


@pytest.fixture(scope="module")
def certs(tmp_path_factory):
    return make_certificates(tmp_path_factory.mktemp("tls"))


@pytest.fixture
def tls_server(certs):
    _, cert, key = certs
    s = Server("127.0.0.1", 0, tls_cert=str(cert), tls_key=str(key), max_worlds=4, max_envs=64)
    yield s
    s.stop()


def test_the_remote_vector_env_over_tls_is_the_in_process_one(tls_server, certs):
    ca = certs[0]
    assert tls_server.tls
    far = remote.make_vec(tls_server.address, ENV, 3, tls_ca=str(ca), episode_steps=10)
    near = gym.make_vec(ENV, num_envs=3, vectorization_mode="vector_entry_point", episode_steps=10)
    (o1, _), (o2, _) = far.reset(seed=4), near.reset(seed=4)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    for _ in range(15):
        a = rng.uniform(-1, 1, (3, 2))
        for x, y in zip(far.step(a)[:4], near.step(a)[:4]):
            np.testing.assert_array_equal(x, y)
    far.close()
    # the CA as PEM text works as well as its path
    venv = remote.make_vec(tls_server.address, ENV, 1, tls_ca=ca.read_text())
    venv.reset(seed=0)
    venv.close()
    assert tls_server.world_count() == 0


def test_the_upstream_client_over_tls(tls_server, certs):
    credentials = grpc.ssl_channel_credentials(root_certificates=certs[0].read_bytes())
    channel = grpc.secure_channel(tls_server.address, credentials)
    grpc.channel_ready_future(channel).result(timeout=10)
    conn = connection.Connection(channel)
    env, world = dm_env_adaptor.create_and_join_world(conn, {"env_id": ENV, "num_envs": 2, "seed": 1}, {})
    assert env.reset().first() and env.step({"action": np.zeros((2, 2))}).mid()
    env.close()
    conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
    conn.close()
    channel.close()


def test_a_plaintext_client_gets_a_clear_error(tls_server):
    with pytest.raises(remote.RemoteError) as e:
        remote.make_vec(tls_server.address, ENV, 1)
    assert e.value.code == "UNAVAILABLE" and "only TLS" in e.value.message and "tls_ca" in e.value.message
    channel = grpc.insecure_channel(tls_server.address)
    conn = connection.Connection(channel)
    with pytest.raises(grpc.RpcError) as g:
        conn.send(dm_env_rpc_pb2.CreateWorldRequest())
    assert g.value.code() == grpc.StatusCode.UNAVAILABLE and "TLS" in g.value.details()
    channel.close()
    assert tls_server.world_count() == 0


def test_a_wrong_ca_or_name_is_refused(tls_server, tmp_path):
    other_ca = make_certificates(tmp_path)[0]
    with pytest.raises(ConnectionError, match="over TLS"):
        remote.make_vec(tls_server.address, ENV, 1, tls_ca=str(other_ca), timeout=2.0)
    with pytest.raises(ValueError, match="no PEM certificate"):
        remote.make_vec(tls_server.address, ENV, 1, tls_ca=b"not a certificate")
    with pytest.raises(ValueError, match="cannot read"):
        remote.make_vec(tls_server.address, ENV, 1, tls_ca=str(tmp_path / "missing.pem"))
    with pytest.raises(ValueError, match="needs tls_ca"):
        remote.make_vec(tls_server.address, ENV, 1, tls_server_name="localhost")


def test_a_tls_client_of_a_plaintext_server_times_out_clearly(certs):
    with Server("127.0.0.1", 0) as s:
        with pytest.raises(ConnectionError, match="--tls-cert"):
            remote.make_vec(s.address, ENV, 1, tls_ca=str(certs[0]), timeout=2.0)


def test_bad_certificate_files_are_named(certs, tmp_path):
    ca, cert, key = certs
    with pytest.raises(OSError, match="missing.pem"):
        Server("127.0.0.1", 0, tls_cert=str(tmp_path / "missing.pem"), tls_key=str(key))
    junk = tmp_path / "junk.pem"
    junk.write_text("hello")
    with pytest.raises(OSError, match="no CERTIFICATE"):
        Server("127.0.0.1", 0, tls_cert=str(junk), tls_key=str(key))
    other_key = make_certificates(tmp_path)[2]
    with pytest.raises(OSError, match="does the key belong"):
        Server("127.0.0.1", 0, tls_cert=str(cert), tls_key=str(other_key))
    with pytest.raises(ValueError, match="go together"):
        Server("127.0.0.1", 0, tls_cert=str(cert))


def test_a_non_loopback_bind_needs_tls_and_a_token(certs):
    _, cert, key = certs
    tls = {"tls_cert": str(cert), "tls_key": str(key)}
    # refused before anything binds
    for kw, missing in (({}, "--tls-cert/--tls-key and --token"), ({"token": "t"}, "--tls-cert"), (tls, "--token")):
        with pytest.raises(ValueError, match=missing):
            Server("0.0.0.0", 0, **kw)
    assert serve.main(["--host", "0.0.0.0", "--token", "t"]) == 2
    assert serve.main(["--host", "0.0.0.0", "--tls-cert", str(cert), "--tls-key", str(key)]) == 2
    assert serve.main(["--tls-cert", str(cert)]) == 2


def test_serve_cli_with_tls(certs):
    ca, cert, key = certs
    p = subprocess.Popen(
        [sys.executable, "-m", "gimbal_gym.serve", "--tls-cert", str(cert), "--tls-key", str(key), "--token", "k"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        address = p.stdout.readline().strip().removeprefix("listening on ")
        venv = remote.make_vec(address, ENV, 2, token="k", tls_ca=str(ca))
        venv.reset(seed=0)
        venv.step(np.zeros((2, 2)))
        venv.close()
        with pytest.raises(remote.RemoteError, match="UNAUTHENTICATED"):
            remote.make_vec(address, ENV, 2, token="wrong", tls_ca=str(ca))
        p.terminate()
        assert p.wait(timeout=20) == 0
        assert "serving TLS" in p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
