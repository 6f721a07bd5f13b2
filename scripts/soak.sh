#!/usr/bin/env bash
# The realtime soak (issue 11): realtime cascade, an external 100 Hz position reference from a
# process of its own (stamps = now, like rclpy), two `ros2 topic echo`-style observer processes and
# a DDS participant joining and leaving every 5 s, beside a bare 1 kHz SCHED_FIFO timer (the
# machine's own limit). Prints latched faults (target 0), holds, missed periods next to the bare
# timer, and the lifecycle state at the end (target active); exits non-zero when a fault latched
# or the plant is not active at the end.
#
#   scripts/soak.sh [--duration-s S] [--loop-cpu last|none|N]
#       (default 600 s; tests/tests/soak.rs runs 60 s; the plant and both controllers are pinned to
#       the last CPU unless --loop-cpu says otherwise: decision 0010, "own stalls")
#
# Needs root: everything runs in a loopback-only network namespace the soak makes.
set -euo pipefail
cd "$(dirname "$0")/.."
duration=600
loop_cpu=last
while [ "$#" -gt 0 ]; do
    case "$1" in
        --duration-s) [ "$#" -ge 2 ] || { echo "$0: --duration-s needs seconds" >&2; exit 2; }; duration=$2; shift 2 ;;
        --duration-s=*) duration=${1#--duration-s=}; shift ;;
        --loop-cpu) [ "$#" -ge 2 ] || { echo "$0: --loop-cpu needs last, none or a CPU index" >&2; exit 2; }; loop_cpu=$2; shift 2 ;;
        --loop-cpu=*) loop_cpu=${1#--loop-cpu=}; shift ;;
        -h|--help) sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "$0: unknown option '$1' (see --help)" >&2; exit 2 ;;
    esac
done
# the workspace's one build (decision 0019): after scripts/test.sh it compiles nothing
scripts/build.sh >&2
target_dir=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
exec "$target_dir/release/examples/soak" --duration-s "$duration" --loop-cpu "$loop_cpu"
