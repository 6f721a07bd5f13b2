#!/usr/bin/env bash
# Runs a command inside a private network namespace that has only loopback (with multicast), so
# that no DDS traffic can leave the machine. The namespace is always deleted afterwards.
#
#   scripts/netns_run.sh NAME -- CMD [ARGS...]
#
# Also sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (honoured by limbact_ros) and a CYCLONEDDS_URI
# that keeps Cyclone DDS on lo with unicast discovery to 127.0.0.1. Needs root (ip netns).
set -euo pipefail

if [ "$#" -lt 3 ] || [ "$2" != "--" ]; then
    echo "usage: $0 NAME -- CMD [ARGS...]" >&2
    exit 2
fi
name=$1
shift 2
here=$(cd "$(dirname "$0")" && pwd)

if ip netns list | grep -qw -- "$name"; then
    echo "$0: network namespace '$name' already exists; pick another name or 'ip netns del $name'" >&2
    exit 2
fi
ip netns add "$name"
trap 'ip netns del "$name" 2>/dev/null || true' EXIT INT TERM
ip netns exec "$name" ip link set lo up
ip netns exec "$name" ip link set lo multicast on
ip netns exec "$name" ip route add 224.0.0.0/4 dev lo

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_LOCALHOST_ONLY=1
export CYCLONEDDS_URI="file://$here/cyclonedds-loopback.xml"

set +e
ip netns exec "$name" "$@"
rc=$?
set -e
exit "$rc"
