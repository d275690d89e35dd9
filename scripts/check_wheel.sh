#!/usr/bin/env bash
# Build gimbal-gym's wheel with `pip wheel .` and check it as a user meets it:
#  - one abi3 wheel (tag cp310-abi3: CPython's stable ABI, every CPython >= 3.10) holding both
#    packages, gimbal_gym with its extension and gimbal_agents, every file listed in its RECORD
#    with the right hash, and every tracked file of the two source roots in it;
#  - installed with pip into a fresh venv of each interpreter of $CHECK_WHEEL_PYTHONS (default
#    python3), and run from outside the source tree: gymnasium.make("gimbal_gym/Compensation-v0")
#    resets and steps, `gimbal-gym --help` lists the commands (those of gimbal_agents too),
#    `gimbal-gym study --help` and `gimbal-gym residual-floor --help` answer, and `gimbal-gym
#    serve` starts, prints its `listening on HOST:PORT` line, accepts a connection there and
#    stops on Ctrl-C (SIGINT) with exit status 0.
# Usage: bash scripts/check_wheel.sh [WHEEL]    WHEEL: check this wheel instead of building one
# Environment: PYTHON (builds the wheel; default python3), CHECK_WHEEL_PYTHONS (space-separated
# interpreters to install it into; default "$PYTHON"), CHECK_WHEEL_OUT (keep the wheel in this
# directory; default a temporary one, removed at the end).
# Needs: a Rust toolchain (to build), and PyPI for the wheel's dependencies.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
python=${PYTHON:-python3}
pythons=${CHECK_WHEEL_PYTHONS:-$python}
work=$(mktemp -d "${TMPDIR:-/tmp}/gimbal-wheel-check.XXXXXX")
server_pid=
cleanup() {
    [ -n "$server_pid" ] && kill "$server_pid" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "check_wheel: FAILED: $*" >&2; exit 1; }

if [ $# -ge 1 ]; then
    wheel=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
    [ -f "$wheel" ] || fail "no wheel $1"
else
    out=${CHECK_WHEEL_OUT:-$work/dist}
    mkdir -p "$out"
    echo "== pip wheel . (into $out)"
    start=$(date +%s)
    "$python" -m pip wheel --quiet --disable-pip-version-check --no-deps --wheel-dir "$out" . \
        || fail "pip wheel . did not build"
    wheel=$(ls -t "$out"/gimbal_gym-*.whl | head -n 1)
    echo "   built in $(( $(date +%s) - start )) s"
fi
name=$(basename "$wheel")
echo "== $name: $(du -k "$wheel" | cut -f1) KiB"
case "$name" in
    gimbal_gym-*-cp310-abi3-*.whl) ;;
    *) fail "$name is not an abi3 wheel for CPython >= 3.10 (expected the tag cp310-abi3)" ;;
esac

# the contents: both packages, the extension, a RECORD that matches, every tracked source file
tracked=$work/tracked.txt
if git -C "$root" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    (git -C "$root/envs" ls-files gimbal_gym; git -C "$root/agents" ls-files gimbal_agents) > "$tracked"
else
    : > "$tracked"
fi
"$python" - "$wheel" "$tracked" <<'EOF' || fail "the wheel's contents"
import base64, hashlib, sys, zipfile

wheel, tracked = sys.argv[1], sys.argv[2]
z = zipfile.ZipFile(wheel)
names = set(z.namelist())
record = next(n for n in names if n.endswith(".dist-info/RECORD"))
rows = [line.split(",") for line in z.read(record).decode().splitlines() if line]
listed = {r[0] for r in rows}
assert listed == names, f"RECORD and the archive differ: {sorted(listed ^ names)[:5]}"
for path, digest, size in rows:
    if path == record:
        continue
    data = z.read(path)
    want = "sha256=" + base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    assert digest == want and int(size) == len(data), f"RECORD's hash or size of {path} is wrong"
core = [n for n in names if n.startswith("gimbal_gym/_core.") and n.endswith((".so", ".pyd"))]
assert core and all(".abi3." in n or n.endswith(".pyd") for n in core), f"the extension is not abi3: {core}"
for must in ("gimbal_gym/__init__.py", "gimbal_gym/_core.pyi", "gimbal_agents/__init__.py", "gimbal_agents/cli.py"):
    assert must in names, f"{must} is missing"
wanted = [p.strip() for p in open(tracked) if p.strip()]
missing = [p for p in wanted if p not in names]
assert not missing, f"tracked files missing from the wheel: {missing[:5]}"
assert not [n for n in names if n.startswith(("envs/", "agents/"))], "source roots leaked into the wheel"
print(f"   {len(names)} files: the abi3 extension, gimbal_gym, gimbal_agents; RECORD verified;"
      f" all {len(wanted)} tracked files of envs/gimbal_gym and agents/gimbal_agents present")
EOF

for py in $pythons; do
    command -v "$py" >/dev/null || fail "no interpreter $py"
    venv=$work/venv-$(basename "$py")
    echo "== a fresh venv with $("$py" --version 2>&1): pip install $name"
    "$py" -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "$wheel" || fail "pip install into $venv"
    run=$work/elsewhere
    mkdir -p "$run"
    cd "$run"  # outside the source tree: only the installed packages can be imported
    "$venv/bin/python" - <<'EOF' || fail "gymnasium.make from the installed wheel ($py)"
import os, sys
import gymnasium as gym
import gimbal_gym, gimbal_agents

for m in (gimbal_gym, gimbal_agents):
    assert m.__file__.startswith(sys.prefix), f"{m.__name__} imported from {m.__file__}, not the venv"
env = gym.make("gimbal_gym/Compensation-v0")
obs, info = env.reset(seed=0)
assert env.observation_space.contains(obs), "the first observation is outside the space"
for _ in range(10):
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
assert env.observation_space.contains(obs) and float(reward) == float(reward)
env.close()
print(f"   gymnasium.make('gimbal_gym/Compensation-v0'): reset and 10 steps ok (gimbal-gym {gimbal_gym.__version__},"
      f" {os.path.relpath(os.path.dirname(gimbal_gym.__file__), sys.prefix)})")
EOF
    help=$("$venv/bin/gimbal-gym" --help) || fail "gimbal-gym --help ($py)"
    for cmd in bench tune demo serve train reproduce identify study residual-floor; do
        grep -q "^  $cmd " <<<"$help" || fail "gimbal-gym --help does not list $cmd"
    done
    for cmd in study residual-floor; do
        "$venv/bin/gimbal-gym" "$cmd" --help | grep -q "^usage: gimbal-gym $cmd" || fail "gimbal-gym $cmd --help"
    done
    echo "   gimbal-gym --help lists $(grep -c '^  [a-z]' <<<"$help") commands; study and residual-floor answer --help"
    # the benchmarks' one home: every tool of gimbal-gym bench runs from the wheel
    for tool in server-load soak parallel rollout-hash step-loop; do
        "$venv/bin/gimbal-gym" bench "$tool" --help | grep -q "^usage: gimbal-gym bench $tool" \
            || fail "gimbal-gym bench $tool --help"
    done
    "$venv/bin/gimbal-gym" bench step-loop raw 4 1 10 | grep -q "^raw 4 x 1:" || fail "gimbal-gym bench step-loop"
    echo "   gimbal-gym bench's tools answer --help; step-loop runs"
    log=$work/serve.log
    "$venv/bin/gimbal-gym" serve --port 0 > "$log" 2> "$log.err" &
    server_pid=$!
    line=
    for _ in $(seq 1 300); do
        line=$(head -n 1 "$log" 2>/dev/null || true)
        [ -n "$line" ] && break
        kill -0 "$server_pid" 2>/dev/null || break
        sleep 0.1
    done
    case "$line" in
        "listening on "*) ;;
        *) fail "gimbal-gym serve printed no 'listening on' line: '$line' $(cat "$log.err")" ;;
    esac
    address=${line#listening on }
    "$venv/bin/python" -c "
import socket, sys
host, port = sys.argv[1].rsplit(':', 1)
socket.create_connection((host.strip('[]'), int(port)), timeout=10).close()
" "$address" || fail "nothing accepts a connection at $address"
    kill -INT "$server_pid"
    status=0
    wait "$server_pid" || status=$?
    server_pid=
    [ "$status" -eq 0 ] || fail "gimbal-gym serve exited with status $status on SIGINT: $(cat "$log.err")"
    echo "   gimbal-gym serve: '$line', accepted a connection, stopped on SIGINT (status 0)"
    cd "$root"
done
echo "== wheel OK: $name"
