#!/usr/bin/env bash
# The main job: the paper's experiment matrix on the ROS 2 node graph, recorded and reported.
#
#   scripts/run_experiments.sh [--out DIR] [--realtime] [--quick] [--container|--separate] [--secure] [-- SCENARIO_OPTIONS...]
#
#   --out DIR     results folder (default: results/); summary.json, report.md, index.html,
#                 figures/, runs/<id>/{signals.csv,bag/,messages.json}, logs/
#   --realtime    run on the wall clock (1 kHz timers) instead of lockstep simulation
#   --quick       reduced matrix (1 s chirps at 5 and 50 N·m, steps of 10 and 50 mrad)
#   --container   plant_sim, the three controllers and the scenario as nodes of one process
#                 (limbact_container; the loop topics in-process, on DDS for every DDS subscriber);
#                 the default in lockstep (docs/decisions/0017-container.md)
#   --separate    every node its own process (the default in realtime)
#   --secure      DDS Security, enforced: every node with its SROS2 enclave of the keystore
#                 $LIMBACT_KEYSTORE (made by scripts/keystore.sh if missing; default DIR/keystore)
#   after --       passed to the scenario node (e.g. --only T-MB-50,P-MB-50; see `scenario --help`)
#
# Builds the nodes with scripts/build.sh, the test command's own build, so that after the tests it
# compiles nothing (or uses $LIMBACT_BIN_DIR); makes a loopback-only network namespace (DDS traffic
# never leaves the machine; needs root) unless it already runs in one; starts plant_sim,
# torque_controller, position_controller and scenario in namespace /elbow with the parameter files
# of params/ (as nodes of one container, with diagnostic_controller; or as separate processes,
# diagnostic_controller only with `-- --diagnostic-graph`); stops every process it started on exit,
# Ctrl-C or failure.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)

out="results"
time_mode="lockstep"
quick=()
scenario_extra=()
hosting=""  # container | separate; empty: the default of the time mode
secure=0
while [ "$#" -gt 0 ]; do
    case "$1" in
        --out) [ "$#" -ge 2 ] || { echo "$0: --out needs a folder" >&2; exit 2; }; out=$2; shift 2 ;;
        --out=*) out=${1#--out=}; shift ;;
        --realtime) time_mode="realtime"; shift ;;
        --quick) quick=(--quick); shift ;;
        --container) hosting="container"; shift ;;
        --separate) hosting="separate"; shift ;;
        --) shift; scenario_extra=("$@"); break ;;
        --secure) secure=1; shift ;;
        -h|--help) sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "$0: unknown option '$1' (see --help)" >&2; exit 2 ;;
    esac
done
if [ -z "$hosting" ]; then
    if [ "$time_mode" = lockstep ]; then hosting="container"; else hosting="separate"; fi
fi
mkdir -p "$out"
out=$(cd "$out" && pwd)

in_loopback_namespace() {
    local n
    for n in /sys/class/net/*; do
        [ "$(basename "$n")" = lo ] || return 1
    done
    return 0
}

# the D-* experiments on the graph (`-- --diagnostic-graph`) need the diagnostic controller; the
# in-process default does not, and an idle process would only take CPU from the matrix. The
# container always hosts it: idle there it costs a clone of each state, and with every publisher of
# valve_command in the process no node keeps a DDS reader for it (decision 0017)
diagnostic_graph=0
for a in "${scenario_extra[@]}"; do
    [ "$a" = --diagnostic-graph ] && diagnostic_graph=1
done
if [ "$hosting" = container ]; then
    nodes=(limbact_container)
else
    nodes=(plant_sim torque_controller position_controller diagnostic_controller scenario)
fi

if [ "${LIMBACT_EXPERIMENTS_INSIDE:-0}" != 1 ]; then
    # ---- outside: binaries, then the namespace
    bin_dir=${LIMBACT_BIN_DIR:-}
    missing=0
    for n in "${nodes[@]}"; do
        [ -n "$bin_dir" ] && [ -x "$bin_dir/$n" ] || missing=1
    done
    if [ "$missing" = 1 ]; then
        # the workspace's one build (decision 0019): after scripts/test.sh it compiles nothing
        echo "== building the nodes (release, scripts/build.sh)" >&2
        "$repo/scripts/build.sh" >&2
        target_dir=$(cd "$repo" && cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])' 2>/dev/null || echo "$repo/target")
        bin_dir="$target_dir/release"
    fi
    export LIMBACT_BIN_DIR=$bin_dir
    export LIMBACT_EXPERIMENTS_INSIDE=1
    if [ "$secure" = 1 ]; then
        keystore=${LIMBACT_KEYSTORE:-$out/keystore}
        [ -d "$keystore/enclaves" ] || "$repo/scripts/keystore.sh" create "$keystore" --namespace /elbow >&2
        export ROS_SECURITY_KEYSTORE=$(cd "$keystore" && pwd)
        export ROS_SECURITY_ENABLE=true
        export ROS_SECURITY_STRATEGY=Enforce
    fi
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    export ROS_LOCALHOST_ONLY=1
    if in_loopback_namespace; then
        exec "$0" --out "$out" $([ "$time_mode" = realtime ] && echo --realtime) "${quick[@]}" "--$hosting" -- "${scenario_extra[@]}"
    fi
    if [ "$(id -u)" != 0 ]; then
        echo "$0: needs root to make a loopback-only network namespace (ip netns), or run it inside one" >&2
        exit 1
    fi
    # a namespace left by a run that was killed with SIGKILL (no trap could run): remove it
    for stale in $(ip netns list 2>/dev/null | awk '{print $1}' | grep '^limbact-exp-[0-9]*$' || true); do
        kill -0 "${stale#limbact-exp-}" 2>/dev/null || ip netns del "$stale" 2>/dev/null || true
    done
    ns="limbact-exp-$$"
    child=""
    cleanup_outer() {
        trap - EXIT INT TERM
        if [ -n "$child" ] && kill -0 "$child" 2>/dev/null; then
            kill -TERM "$child" 2>/dev/null || true
            wait "$child" 2>/dev/null || true
        fi
        ip netns del "$ns" 2>/dev/null || true
    }
    trap cleanup_outer EXIT
    trap 'cleanup_outer; exit 130' INT
    trap 'cleanup_outer; exit 143' TERM
    ip netns add "$ns"
    ip netns exec "$ns" ip link set lo up
    ip netns exec "$ns" ip link set lo multicast on
    ip netns exec "$ns" ip route add 224.0.0.0/4 dev lo
    # the inner script dies with this one, even on SIGKILL (parent-death signal)
    ip netns exec "$ns" setpriv --pdeathsig TERM -- "$0" --out "$out" $([ "$time_mode" = realtime ] && echo --realtime) "${quick[@]}" "--$hosting" -- "${scenario_extra[@]}" &
    child=$!
    set +e
    wait "$child"
    rc=$?
    set -e
    child=""
    exit "$rc"
fi

# ---- inside the loopback-only namespace: start the graph, run the scenario, stop everything
in_loopback_namespace || { echo "$0: refusing to start DDS outside a loopback-only network namespace" >&2; exit 1; }
bin_dir=${LIMBACT_BIN_DIR:?}
log_dir="$out/logs"
mkdir -p "$log_dir"
ros_ns="/elbow"
pids=()
cleanup() {
    trap - EXIT INT TERM
    local p
    for p in "${pids[@]}"; do
        kill -TERM "$p" 2>/dev/null || true
    done
    for _ in $(seq 1 20); do
        local alive=0
        for p in "${pids[@]}"; do
            kill -0 "$p" 2>/dev/null && alive=1
        done
        [ "$alive" = 0 ] && break
        sleep 0.1
    done
    for p in "${pids[@]}"; do
        kill -KILL "$p" 2>/dev/null || true
        wait "$p" 2>/dev/null || true
    done
}
trap cleanup EXIT
trap 'cleanup; exit 130' INT
trap 'cleanup; exit 143' TERM

# --secure: each process its enclave (ROS_SECURITY_* come from outside)
enclave() { [ "${ROS_SECURITY_ENABLE:-}" = true ] && echo "--enclave $ros_ns/$1" || true; }
start_node() {
    local name=$1 params=$2
    # shellcheck disable=SC2046
    setpriv --pdeathsig TERM -- "$bin_dir/$name" --ros-args --params-file "$repo/params/$params" -r "__ns:=$ros_ns" -p "time_mode:=$time_mode" $(enclave "$name") \
        >"$log_dir/$name.log" 2>&1 &
    pids+=("$!")
}
commit=$(git -C "$repo" rev-parse HEAD 2>/dev/null || echo unknown)
dirty=unknown
if [ "$commit" != unknown ]; then
    if [ -z "$(git -C "$repo" status --porcelain 2>/dev/null)" ]; then dirty=false; else dirty=true; fi
fi
scenario_args=(--out "$out" "${quick[@]}" --git-commit "$commit" --git-dirty "$dirty" "${scenario_extra[@]}"
    --params "$repo/params/plant_sim.yaml" --params "$repo/params/torque_controller.yaml" --params "$repo/params/position_controller.yaml")
echo "== running the experiment matrix ($time_mode, nodes: $hosting) in namespace $ros_ns; logs in $log_dir" >&2
cd "$repo"
if [ "$hosting" = container ]; then
    # one process: every node takes its section of the parameter files, the scenario its own
    # options; the nodes' start-up lines go to the log only, the scenario's progress to the terminal too
    files=(--params-file "$repo/params/plant_sim.yaml" --params-file "$repo/params/torque_controller.yaml"
        --params-file "$repo/params/position_controller.yaml" --params-file "$repo/params/diagnostic_controller.yaml")
    setpriv --pdeathsig TERM -- "$bin_dir/limbact_container" \
        --nodes plant_sim,torque_controller,position_controller,diagnostic_controller,scenario "${scenario_args[@]}" \
        --ros-args "${files[@]}" -r "__ns:=$ros_ns" -p "time_mode:=$time_mode" $(enclave limbact_container) >"$out/metrics.md" \
        2> >(tee "$log_dir/limbact_container.log" | grep --line-buffered -v '^\[INFO\] \[' >&2) &
    pids+=("$!")
else
    start_node plant_sim plant_sim.yaml
    start_node torque_controller torque_controller.yaml
    start_node position_controller position_controller.yaml
    if [ "$diagnostic_graph" = 1 ]; then
        start_node diagnostic_controller diagnostic_controller.yaml
    fi
    setpriv --pdeathsig TERM -- "$bin_dir/scenario" "${scenario_args[@]}" \
        --ros-args -r "__ns:=$ros_ns" -p "time_mode:=$time_mode" $(enclave scenario) >"$out/metrics.md" &
    pids+=("$!")
fi
scenario_pid=$!
set +e
wait "$scenario_pid"
rc=$?
set -e
for i in "${!pids[@]}"; do
    p=${pids[$i]}
    if ! kill -0 "$p" 2>/dev/null && [ "$p" != "$scenario_pid" ]; then
        echo "$0: ${nodes[$i]} exited early; see $log_dir/${nodes[$i]}.log" >&2
    fi
done
if [ "$rc" = 0 ]; then
    cat "$out/metrics.md"
    echo "== results in $out: report.md, index.html, summary.json, figures/, runs/<id>/ (bag/, signals.csv)" >&2
else
    echo "$0: the scenario failed (exit $rc); logs in $log_dir" >&2
fi
exit "$rc"
