#!/usr/bin/env bash
# The project's test command (README "Testing"; .ci/run runs exactly this).
# Rust: every crate's unit and integration tests, release profile (the simulations are heavy).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --workspace --locked "$@"
