#!/usr/bin/env bash
# cargo, for colcon (scripts/check_colcon.sh sets CARGO_COMMAND to this file). colcon-core reads a
# command's captured output line by line through asyncio's StreamReader, whose line limit is 64 KiB;
# `cargo metadata` prints the whole workspace as one JSON line, and this workspace's is over 64 KiB
# (78 KB at 28 members), so colcon-cargo got an empty stdout and failed with a JSONDecodeError. The
# same JSON, indented one key per line, passes; every other cargo call goes through unchanged.
set -euo pipefail
cargo_bin=${LIMBACT_REAL_CARGO:-cargo}
if [ "${1:-}" = metadata ]; then
    "$cargo_bin" "$@" | python3 -m json.tool --indent 1
else
    exec "$cargo_bin" "$@"
fi
