#!/usr/bin/env bash
# The project's test command (README "Testing"; .ci/run runs exactly this).
#   0. the gate, first so that CI fails fast: cargo fmt --check and clippy with warnings as errors;
#   1. builds every crate, node and example in release mode (the process-level tests start them);
#   2. cargo test: unit, integration and process-level DDS tests (each DDS test makes its own
#      loopback-only network namespace and runs inside it);
#   2b. scripts/check_colcon.sh: colcon build of the ROS 2 node packages (SKIP_COLCON=1 skips);
#   3. the Python interop harness (rclpy/ros2cli conventions over Cyclone DDS) in a venv, inside a
#      loopback-only namespace.
# Needs root (ip netns) and python3. SKIP_PYTHON=1 skips step 3.
set -euo pipefail
cd "$(dirname "$0")/.."
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

# Runs "$@" with a time limit of $1 s when nobody is at a terminal (CI): a stalled test must fail
# the run, not hold it until CI's own limit. At a terminal it runs as it is, so Ctrl-C reaches it
# (timeout(1) would move it out of the terminal's process group).
bounded() {
    local limit_s=$1
    shift
    if [ -t 0 ]; then
        "$@"
        return
    fi
    local rc=0
    timeout --kill-after=60 "$limit_s" "$@" || rc=$?
    if [ "$rc" = 124 ]; then
        echo "'$*' did not finish within $limit_s s: stopped" >&2
    fi
    return "$rc"
}

echo "== gate: cargo fmt --check, cargo clippy -D warnings"
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
echo "== cargo build (release: nodes, tools, examples)"
scripts/build.sh   # the one build: cargo build --release --workspace --locked --bins --examples
echo "== cargo test"
# normally about 5 minutes
bounded "${LIMBACT_TEST_TIMEOUT_S:-2700}" cargo test --release --workspace --locked
if [ "${SKIP_COLCON:-0}" != 1 ]; then
    scripts/check_colcon.sh   # colcon build of the node packages (package.xml, ament index)
fi

if [ "${SKIP_PYTHON:-0}" = 1 ]; then
    exit 0
fi
echo "== python interop harness"
target_dir=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
LIMBACT_EXAMPLES_DIR="$target_dir/release/examples" LIMBACT_BIN_DIR="$target_dir/release" \
    bounded "${LIMBACT_PYTEST_TIMEOUT_S:-1200}" \
    scripts/netns_run.sh "limbact-py-$$" -- .venv/bin/python -m pytest tests/python -q
