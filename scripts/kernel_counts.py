"""Instructions and floating-point operations per env-step of the scalar and the SIMD kernel,
counted exactly (no timing): the throughput bench (`benches/throughput.rs`) runs under
`valgrind --tool=callgrind --dump-instr=yes` for two step counts, every executed instruction is
matched to its disassembly (`objdump -d`, the binary and the shared libraries it ran in) and the
difference of the two runs, divided by the env-steps between them, is what one env-step costs.

A flop is one f64 (or f32) add, subtract, multiply, divide or square root in one lane, a fused
multiply-add two: `mulsd` is 1, `vmulpd` on a ymm register 4, `vfmadd231pd` on ymm 8. Moves,
compares, min/max, blends, conversions and integer work count as instructions, not flops.

    .venv/bin/python scripts/kernel_counts.py [--num-envs 256] [--steps 20,60] [--write] [--async]

`--async` also counts the SIMD kernel stepped asynchronously in two halves (the bench's
`--halves`: `recv` of half the envs, then their `send`, with no policy), whose excess over the
synchronous step is the async engine's own instructions per env-step (printed, not stored).

`--write` stores the counts in `envs/gimbal_gym/bench/counts.py`, which the throughput suite
reports beside its measured rates (flop/s and the fraction of the CPU's peak), with the digest of
the sources they were counted on (`source_digest`). A test (`tests/python/test_bench_tools.py`)
compares that digest with the tree's, so counts that a change to the stepped code left stale fail
the test suite until they are counted again.

A developer's tool of the source tree, not a `gimbal-gym bench` command: it builds and runs the
cargo bench (cargo, valgrind and objdump on the PATH) and writes a source file of the package,
none of which an installed wheel has.
"""

from __future__ import annotations

import argparse
import glob
import hashlib
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
from collections import defaultdict

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: The sources the counted run executes: the crate's code but the server, the Python bindings
#: and the training code, which a batch step never calls, and the bench binary counted; with
#: Cargo.toml's release and bench profiles (the code generation). The toolchain's version and
#: the dependencies' (`libm`'s sines among them) are not covered.
COUNTED_SOURCES = ("src", "benches/throughput.rs")
UNCOUNTED_SOURCES = ("src/server", "src/python", "src/learn")
FLOP_OPS = ("add", "sub", "mul", "div", "sqrt")
FMA = re.compile(r"^vf(n)?m(add|sub)(132|213|231)(sd|ss|pd|ps)$")
PLAIN = re.compile(r"^v?(add|sub|mul|div|sqrt)(sd|ss|pd|ps)$")


def source_digest(root: str = ROOT) -> str:
    """A digest of the counted sources (`COUNTED_SOURCES`) and Cargo.toml's release and bench
    profiles, without their comments and whitespace: a change of code changes it, a change of
    comments or formatting does not."""
    paths = []
    for top in COUNTED_SOURCES:
        full = os.path.join(root, top)
        if os.path.isfile(full):
            paths.append(top)
            continue
        for d, _, files in os.walk(full):
            rel = os.path.relpath(d, root)
            if any(rel == u or rel.startswith(u + os.sep) for u in UNCOUNTED_SOURCES):
                continue
            # (a module's unit tests, `tests.rs`, are not in the bench binary)
            paths += [os.path.join(rel, f) for f in files if f.endswith(".rs") and f != "tests.rs"]
    h = hashlib.sha256()
    for rel in sorted(p.replace(os.sep, "/") for p in paths):
        with open(os.path.join(root, rel), encoding="utf-8") as f:
            code = re.sub(r"//[^\n]*", "", f.read())
        h.update(rel.encode() + b"\0" + re.sub(r"\s+", "", code).encode() + b"\0")
    with open(os.path.join(root, "Cargo.toml"), encoding="utf-8") as f:
        profiles = re.findall(r"^\[profile\.(?:release|bench)\][^\[]*", f.read(), flags=re.M)
    h.update(re.sub(r"(#[^\n]*)|\s+", "", "".join(profiles)).encode())
    return h.hexdigest()[:16]


def bench_binary() -> str:
    """The throughput bench, built (release) if needed; the newest one."""
    subprocess.run(
        ["cargo", "bench", "--bench", "throughput", "--no-run"],
        cwd=ROOT,
        check=True,
        env={**os.environ, "CARGO_BUILD_JOBS": os.environ.get("CARGO_BUILD_JOBS", "1")},
        capture_output=True,
    )
    found = [
        p
        for p in glob.glob(os.path.join(ROOT, "target/release/deps/throughput-*"))
        if os.access(p, os.X_OK) and "." not in os.path.basename(p)
    ]
    return max(found, key=os.path.getmtime)


def lanes(mnemonic: str, operands: str) -> tuple[int, str] | None:
    """`(flops, precision)` of one instruction, or None for one that is not FP arithmetic."""
    m = FMA.match(mnemonic)
    per_lane = 2 if m else 1
    kind = m.group(4) if m else None
    if not m:
        p = PLAIN.match(mnemonic)
        if not p:
            return None
        kind = p.group(2)
    assert kind is not None
    if kind in ("sd", "ss"):
        width = 1
    else:
        bits = 512 if "%zmm" in operands else 256 if "%ymm" in operands else 128
        width = bits // (64 if kind == "pd" else 32)
    return per_lane * width, "f64" if kind in ("sd", "pd") else "f32"


def disassembly(path: str) -> dict[int, tuple[str, str]]:
    """Address -> (mnemonic, operands) of every instruction of the object at `path`."""
    out = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", path], capture_output=True, text=True, check=True
    ).stdout
    table = {}
    for line in out.splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m:
            table[int(m.group(1), 16)] = (m.group(2), m.group(3))
    return table


def instruction_counts(callgrind_out: str) -> dict[str, dict[int, int]]:
    """Object path -> {instruction address: times executed} from a `--dump-instr=yes` profile
    (self costs only: the lines after `calls=` carry the callee's inclusive cost)."""
    counts: dict[str, dict[int, int]] = defaultdict(lambda: defaultdict(int))
    names: dict[str, str] = {}
    obj, addr, skip, npos = "", 0, False, 1
    with open(callgrind_out) as f:
        for line in f:
            line = line.rstrip("\n")
            if not line:
                continue
            if line.startswith("positions:"):
                npos = len(line.split()) - 1  # "instr" or "instr line"
                continue
            if line.startswith(("ob=", "cob=")):
                m = re.match(r"c?ob=\((\d+)\)(?: (.*))?", line)
                if m:
                    if m.group(2):
                        names[m.group(1)] = m.group(2)
                    if line.startswith("ob="):
                        obj = names.get(m.group(1), "")
                continue
            if line.startswith("calls="):
                skip = True
                continue
            c = line[0]
            if c.isdigit() or c in "+-*" or line.startswith("0x"):
                parts = line.split()
                pos = parts[0]
                if pos.startswith("0x"):
                    addr = int(pos, 16)
                elif pos.startswith("+"):
                    addr += int(pos[1:], 0)
                elif pos.startswith("-"):
                    addr -= int(pos[1:], 0)
                elif pos != "*":
                    addr = int(pos, 0)
                if skip:
                    skip = False
                    continue
                if len(parts) > npos:
                    counts[obj][addr] += int(parts[npos])
            # (fn=, fl=, cfn=, ... lines name things; they carry no cost)
    return counts


def profile(binary: str, kernel: str, n: int, steps: int, workdir: str, mode: str = "--only") -> dict[str, float]:
    """Totals of one run: instructions, f64 and f32 flops, FP arithmetic instructions. `mode`:
    the bench's `--only` (`steps` synchronous steps of `n` envs) or `--halves` (`steps` calls of
    `n / 2` envs each, `recv` and `send`), one thread."""
    out = os.path.join(workdir, f"cg.{kernel}.{mode.strip('-')}.{steps}")
    subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            "--dump-instr=yes",
            f"--callgrind-out-file={out}",
            binary,
            mode,
            f"{n},1,{steps}",
            "--kernel",
            kernel,
        ],
        check=True,
        capture_output=True,
    )
    totals = {"instructions": 0.0, "flops_f64": 0.0, "flops_f32": 0.0, "fp_instructions": 0.0}
    for obj, by_addr in instruction_counts(out).items():
        if not obj or not os.path.exists(obj):
            totals["instructions"] += sum(by_addr.values())
            continue
        dis = disassembly(obj)
        for a, k in by_addr.items():
            totals["instructions"] += k
            ins = dis.get(a)
            if ins is None:
                continue
            fl = lanes(*ins)
            if fl is not None:
                totals["fp_instructions"] += k
                totals["flops_" + fl[1]] += k * fl[0]
    return totals


def counts(n: int = 256, steps: tuple[int, int] = (20, 60), halves: bool = False) -> dict[str, dict[str, float]]:
    """Per env-step, for each kernel: instructions, f64 and f32 flops, FP arithmetic
    instructions (the difference of runs of `steps` batch steps of `n` envs). `halves`: also
    `simd_halves`, the SIMD kernel stepped asynchronously in two halves (`steps` calls of `n / 2`
    envs), whose excess over `simd` is the async engine's own cost per env-step."""
    binary = bench_binary()
    out = {}
    with tempfile.TemporaryDirectory() as work:
        for kernel in ("scalar", "simd"):
            a, b = (profile(binary, kernel, n, s, work) for s in steps)
            env_steps = n * (steps[1] - steps[0])
            out[kernel] = {k: (b[k] - a[k]) / env_steps for k in a}
        if halves:
            a, b = (profile(binary, "simd", n, s, work, "--halves") for s in steps)
            env_steps = n // 2 * (steps[1] - steps[0])
            out["simd_halves"] = {k: (b[k] - a[k]) / env_steps for k in a}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--num-envs", type=int, default=256)
    ap.add_argument("--steps", default="20,60", help="the two step counts whose difference is counted")
    ap.add_argument("--write", action="store_true", help="store the counts in envs/gimbal_gym/bench/counts.py")
    ap.add_argument(
        "--async",
        dest="halves",
        action="store_true",
        help="also count the SIMD kernel stepped in two halves (send/recv), printed, not stored",
    )
    a = ap.parse_args()
    s1, s2 = (int(x) for x in a.steps.split(","))
    c = counts(a.num_envs, (s1, s2), a.halves)
    print(json.dumps(c, indent=1))
    for k, v in c.items():
        print(
            f"{k}: {v['instructions']:,.0f} instructions, {v['flops_f64']:,.0f} f64 flop, {v['flops_f32']:,.0f} f32 flop per env-step"
        )
    if a.write:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        path = os.path.join(ROOT, "envs/gimbal_gym/bench/counts.py")
        with open(path, "w") as f:
            f.write(
                '"""Instructions and flops per env-step of the two kernels, counted by `scripts/kernel_counts.py`\n'
                '(callgrind, Compensation-v0 with randomization="paper"): what the throughput suite\'s\n'
                'flop/s and fraction of peak are computed from. Written by `scripts/kernel_counts.py --write`."""\n\n'
                f"#: Where the counts were taken (`digest`: `scripts/kernel_counts.py`'s `source_digest`).\nSOURCE = {json.dumps({'commit': commit, 'digest': source_digest(), 'num_envs': a.num_envs, 'steps': [s1, s2], 'machine': platform.machine()})}\n\n"
                "#: Per env-step, by kernel.\nCOUNTS = {\n"
                + "".join(
                    f"    {json.dumps(k)}: {json.dumps({m: round(x, 1) for m, x in v.items()})},\n"
                    for k, v in c.items()
                    if k != "simd_halves"
                )
                + "}\n"
            )
        print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
