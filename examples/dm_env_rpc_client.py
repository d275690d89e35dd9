"""Drive a gimbal-gym server with DeepMind's own client: the upstream ``dm_env_rpc`` package's
``Connection`` and its ``dm_env`` adaptor, nothing of gimbal_gym on the client side.

    gimbal-gym serve --port 50051 &                 # or: python -m gimbal_gym.serve --port 50051
    python examples/dm_env_rpc_client.py --address 127.0.0.1:50051 --episodes 2

Without ``--address`` it starts a server in this process on a free loopback port. It creates a
world of 4 Compensation envs (seed 0, 200-step episodes), joins it through the dm_env adaptor,
runs ``--episodes`` episodes with a zero action (the inner PID alone), prints each episode's mean
reward per env and step, then leaves and destroys the world. Needs the ``remote`` extra.
"""

from __future__ import annotations

import argparse
import sys

import grpc
import numpy as np
from dm_env_rpc.v1 import connection, dm_env_adaptor, dm_env_rpc_pb2


def run(address: str, episodes: int, num_envs: int, token: str | None) -> list[float]:
    # gRPC's channels receive at most 4 MiB a message by default: the adaptor requests every
    # observation, some 0.8 kB an env, so a world of more than about 5000 envs needs the limit raised
    channel = grpc.insecure_channel(address, options=[("grpc.max_receive_message_length", -1)])
    grpc.channel_ready_future(channel).result(timeout=10)
    metadata = [("authorization", f"Bearer {token}")] if token else None
    with connection.Connection(channel, metadata=metadata) as conn:
        world = dm_env_adaptor.create_world(
            conn,
            {"env_id": "gimbal_gym/Compensation-v0", "num_envs": num_envs, "seed": 0, "episode_steps": 200},
        )
        env = dm_env_adaptor.join_world(conn, world, {})
        spec = env.action_spec()["action"]
        action = {"action": np.zeros(spec.shape, dtype=spec.dtype)}
        means = []
        for episode in range(episodes):
            timestep = env.reset()
            total, steps = np.zeros(num_envs), 0
            while True:
                timestep = env.step(action)
                total += timestep.reward
                steps += 1
                if timestep.last():  # every env's episode ended (INTERRUPTED: a time limit)
                    break
            means.append(float(total.mean() / steps))
            print(f"episode {episode}: {steps} steps, mean reward {means[-1]:.6f}")
        env.close()  # LeaveWorld
        conn.send(dm_env_rpc_pb2.DestroyWorldRequest(world_name=world))
    channel.close()
    return means


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--address", default=None, help="HOST:PORT of a running server (default: start one here)")
    p.add_argument("--token", default=None, help="the server's --token, if it has one")
    p.add_argument("--episodes", type=int, default=2, help="episodes to run (default: 2)")
    p.add_argument("--num-envs", type=int, default=4, help="envs in the world (default: 4)")
    args = p.parse_args(argv)
    if args.episodes < 1 or args.num_envs < 1:
        p.error("--episodes and --num-envs must be >= 1")
    server = None
    address = args.address
    if address is None:
        from gimbal_gym._core import Server

        server = Server("127.0.0.1", 0, token=args.token)
        address = server.address
    try:
        run(address, args.episodes, args.num_envs, args.token)
    finally:
        if server is not None:
            server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
