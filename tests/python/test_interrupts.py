"""Ctrl-C during long Rust calls: each checks for signals about every 50 ms with the GIL released,
so SIGINT raises KeyboardInterrupt promptly (it used to wait for the whole call, 38 s and more),
and the object it was called on stays usable."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
from conftest import interrupt, running

pytestmark = pytest.mark.skipif(os.name != "posix", reason="sends SIGINT to a child process")

# Each call runs for several seconds (5-30 s on 2 cores); the child prints READY before it and, after the
# KeyboardInterrupt, the seconds it took and whether a short follow-up call on the same objects
# works.
CALLS = {
    "controllers.run": (
        "c = ctl.PID()",
        "ctl.run(c, reference.paper_set(1), 30.0, spec=FINE)",
        "ctl.run(c, reference.paper_set(1), 0.01, spec=FINE)",
    ),
    "Plant.run": (
        "p = gg.Plant(spec=FINE); p.reset([0, 0, 0, 0]); u = np.zeros((100_000, 2))",
        "p.run(u)",
        "p.run(np.zeros((3, 2)))",
    ),
    "dynamics.forward": (
        "x = np.zeros((5_000_000, 4))",
        "gg.dynamics.forward(x, [0.01, 0.0])",
        "gg.dynamics.forward(x[:3], [0.01, 0.0])",
    ),
    "nn.dataset": (
        "kw = dict(randomization=FINE, coverage_deg=[2.0, 5.0])",
        "gg.nn.dataset(**kw)",
        "gg.nn.dataset(randomization=FINE, duration=0.05, coverage_deg=[])",
    ),
    "VectorEnv.recv": (
        # one step, which a loaded machine could finish between the send and the SIGINT when it
        # took about 0.3 s (8000 envs at FINE): 20000 envs at 500 substeps a period take 4 s or more
        "import gymnasium as gym; s = FINE.to_dict(); s['nominal']['options']['physics_dt'] = 2e-6; "
        "v = gym.make_vec('gimbal_gym/Compensation-v0', num_envs=20000, batch_size=20000, num_threads=1, "
        "vectorization_mode='vector_entry_point', randomization=gg.RandomizationSpec.from_dict(s)); "
        "v.reset(seed=0); v.send(np.zeros((20000, 2)))",
        "v.recv()",
        "assert v.in_flight == 20000; v.close()",
    ),
    "RemoteVectorEnv.step": (
        # a world on a server in this process: the client's wait is what is interrupted, and the
        # connection is closed after (the answer's place in the stream is lost); 1e-7 s substeps
        # make a step of the server's two threads last 3 s or more
        "from gimbal_gym import remote; from gimbal_gym._core import Server; srv = Server('127.0.0.1', 0); "
        "s = FINE.to_dict(); s['nominal']['options']['physics_dt'] = 1e-7; "
        "v = remote.make_vec(srv.address, 'gimbal_gym/Compensation-v0', 20000, "
        "randomization=gg.RandomizationSpec.from_dict(s)); v.reset(seed=0); a = np.zeros((20000, 2))",
        "v.step(a)",
        # (the server's thread still steps the world for seconds: leave without waiting for it)
        "assert v._conn.closed; v.close(); print('INTERRUPTED', flush=True); os._exit(0)",
    ),
    "dynamics.simulate": (
        "u = np.zeros((100_000, 2))",
        "gg.dynamics.simulate([0, 0, 0, 0], u, dt=1e-3, physics_dt=1e-5, input='voltage')",
        "gg.dynamics.simulate([0, 0, 0, 0], u[:3], dt=1e-3, input='voltage')",
    ),
}

CHILD = """
import os, signal, sys, time
# a parent that ignores SIGINT (a background job of a non-interactive shell) passes SIG_IGN on,
# and Python then installs no KeyboardInterrupt handler: install it, as an interactive shell has it
signal.signal(signal.SIGINT, signal.default_int_handler)
import numpy as np
import gimbal_gym as gg
from gimbal_gym import controllers as ctl, reference
spec = gg.RandomizationSpec.preset("paper").to_dict()
spec["nominal"]["options"]["physics_dt"] = 1e-5  # 100 substeps a period: slow enough to interrupt
FINE = gg.RandomizationSpec.from_dict(spec)
{setup}
print("READY", flush=True)
t0 = time.perf_counter()
try:
    {call}
except KeyboardInterrupt:
    took = time.perf_counter() - t0
    {after}
    print(f"INTERRUPTED {{took:.3f}}", flush=True)
    sys.exit(0)
print("FINISHED", flush=True)
"""


@pytest.mark.parametrize("name", sorted(CALLS))
def test_sigint_interrupts_long_calls_promptly(name):
    setup, call, after = CALLS[name]
    code = CHILD.format(setup=setup, call=call, after=after)
    with running([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "READY", proc.stderr.read() if proc.stderr else ""
        time.sleep(0.3)
        out, err, waited = interrupt(proc, 60)
    assert proc.returncode == 0 and "INTERRUPTED" in out, (name, out, err[-2000:])
    # 50 ms checks; the bound leaves room for a loaded CI machine (the call itself runs 5 s or more)
    assert waited < 1.5, f"{name}: KeyboardInterrupt {waited:.2f} s after SIGINT"
