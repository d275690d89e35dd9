"""``gimbal-gym serve``: the environment server, DeepMind's dm_env_rpc v1 protocol over gRPC.

Prints ``listening on HOST:PORT`` as its first line (the real port with ``--port 0``), serves
until SIGTERM or Ctrl-C, then shuts down gracefully (open streams end and their worlds are
freed). ``--tls-cert``/``--tls-key`` serve TLS. A non-loopback ``--host`` needs TLS and
``--token`` unless ``--insecure``. The protocol mapping, the limits and TLS: docs/SERVER.md.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

from .cli_args import HelpFormatter, int_in, positive_float

PROG = "gimbal-gym serve"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        print(f"{self.prog}: error: {message} ({self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def _host(text: str) -> str:
    if text == "localhost":
        return "127.0.0.1"
    try:
        return str(ipaddress.ip_address(text.strip("[]")))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an IP address: {text!r} (e.g. 127.0.0.1, ::1, 0.0.0.0)") from None


def _seconds_or_never(text: str) -> float:
    """A number of seconds >= 0 (0: never)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not (math.isfinite(v) and 0 <= v <= 1e9):
        raise argparse.ArgumentTypeError(f"must be seconds in [0, 1e9] (0: never), got {text!r}")
    return v


#: The server's limits: (option, ``Server`` argument, type, default, metavar, help).
LIMITS: tuple[tuple[str, str, Callable[[str], Any], Any, str | None, str], ...] = (
    ("--max-worlds", "max_worlds", int_in(1, 1 << 20), 64, None, "worlds alive at once, all clients (default: 64)"),
    (
        "--max-envs",
        "max_envs",
        int_in(1, (1 << 22) + 1),
        65536,
        None,
        "envs alive at once over all worlds, so also per world (default: 65536)",
    ),
    (
        "--max-message-mb",
        "max_message_mb",
        positive_float(2047.0, " MB"),
        64.0,
        None,
        "largest request in MiB: larger gets RESOURCE_EXHAUSTED (default: 64)",
    ),
    ("--threads", "worker_threads", int_in(1, 1025), None, None, "async worker threads (default: cores, at most 4)"),
    (
        "--max-connections",
        "max_connections",
        int_in(1, 1 << 20),
        1024,
        None,
        "connections open at once; more are closed on accept (default: 1024)",
    ),
    (
        "--max-streams-per-connection",
        "max_streams_per_connection",
        int_in(1, 1 << 16),
        16,
        None,
        "concurrent gRPC streams on one connection (default: 16)",
    ),
    (
        "--idle-timeout",
        "idle_timeout",
        _seconds_or_never,
        300.0,
        "S",
        "close a connection with no stream for S seconds, and end a stream whose client has not read a "
        "response for S seconds (its worlds destroyed); 0: never (default: 300)",
    ),
    (
        "--keepalive",
        "keepalive",
        _seconds_or_never,
        30.0,
        "S",
        "ping every connection every S seconds (HTTP/2 PING); 0: never (default: 30)",
    ),
    (
        "--keepalive-timeout",
        "keepalive_timeout",
        positive_float(1e9, " s"),
        20.0,
        "S",
        "close a connection whose ping is not answered within S seconds (default: 20)",
    ),
)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        formatter_class=HelpFormatter,
        description="Serve the gimbal-gym environments over gRPC with DeepMind's dm_env_rpc v1 protocol "
        "(clients: gimbal_gym.remote.make_vec, or the upstream dm_env_rpc package).",
    )
    p.add_argument("--host", type=_host, default="127.0.0.1", help="address to bind (default: %(default)s, loopback)")
    p.add_argument(
        "--port", type=int_in(0, 65536, "a port"), default=0, help="port to bind; 0 picks a free one (default: 0)"
    )
    p.add_argument(
        "--token",
        default=None,
        help="require the gRPC metadata `authorization: Bearer TOKEN` (required for a non-loopback --host)",
    )
    p.add_argument("--tls-cert", default=None, metavar="PEM", help="serve TLS with this certificate chain (PEM file)")
    p.add_argument("--tls-key", default=None, metavar="PEM", help="the private key of --tls-cert (PEM file)")
    p.add_argument(
        "--insecure",
        action="store_true",
        help="allow a non-loopback --host without TLS or without --token (anyone on the network can then "
        "sniff or run worlds)",
    )
    for flag, _, kind, default, metavar, help_text in LIMITS:
        p.add_argument(flag, type=kind, default=default, metavar=metavar, help=help_text)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    # (an HTTP header value: a client can send visible ASCII alone)
    if args.token is not None and (not args.token or not all("!" <= c <= "~" for c in args.token)):
        print(f"{PROG}: error: --token must be non-empty visible ASCII, without spaces", file=sys.stderr)
        return 2
    if (args.tls_cert is None) != (args.tls_key is None):
        print(f"{PROG}: error: --tls-cert and --tls-key go together", file=sys.stderr)
        return 2
    if not ipaddress.ip_address(args.host).is_loopback and not args.insecure:
        missing = [m for m, ok in (("--tls-cert/--tls-key", args.tls_cert), ("--token", args.token)) if ok is None]
        if missing:
            print(
                f"{PROG}: error: refusing to listen on the non-loopback address {args.host} without "
                f"{' and '.join(missing)} (--insecure allows it)",
                file=sys.stderr,
            )
            return 2
    try:
        from ._core import Server
    except ImportError:
        print(f"{PROG}: error: this build of gimbal-gym has no server (cargo feature `server`)", file=sys.stderr)
        return 1
    stop = threading.Event()

    def _stop(signum, frame):
        stop.set()

    previous = {s: signal.signal(s, _stop) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        try:
            limits = {arg: getattr(args, flag[2:].replace("-", "_")) for flag, arg, *_ in LIMITS}
            server = Server(
                args.host,
                args.port,
                token=args.token,
                tls_cert=args.tls_cert,
                tls_key=args.tls_key,
                insecure=args.insecure,
                **limits,
            )
        except (OSError, ValueError) as e:
            print(f"{PROG}: error: {e}", file=sys.stderr)
            return 1
        host = server.host
        print(f"listening on {f'[{host}]' if ':' in host else host}:{server.port}", flush=True)
        if server.tls:
            print(f"{PROG}: serving TLS ({args.tls_cert})", file=sys.stderr, flush=True)
        while not stop.wait(0.5):
            pass
        print(f"{PROG}: shutting down ({server.world_count()} worlds open)", file=sys.stderr, flush=True)
        server.stop(2.0)
        return 0
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


if __name__ == "__main__":
    sys.exit(main())
