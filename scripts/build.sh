#!/usr/bin/env bash
# The one release build of the workspace (decision 0019): every node, tool, example and the test
# programs, with the one feature set Cargo resolves for the whole workspace. scripts/test.sh builds
# with it, and scripts/run_experiments.sh, scripts/soak.sh and scripts/check_colcon.sh ask for exactly
# the same, so after the test command they find every crate fresh and compile nothing. (A build of
# a few packages, `cargo build -p plant_sim …`, resolves the features of those packages only:
# crates shared with the rest of the workspace, syn, rustix, clap and what depends on them, get
# other features and are compiled again, minutes on a small machine.)
#
#   scripts/build.sh [CARGO_BUILD_OPTIONS...]     e.g. --message-format json
set -euo pipefail
cd "$(dirname "$0")/.."
exec cargo build --release --workspace --locked --bins --examples "$@"
