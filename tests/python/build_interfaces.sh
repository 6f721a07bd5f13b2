#!/usr/bin/env bash
# Generates msgs/limbact_interfaces (and the test copy of control_msgs,
# tests/python/interfaces/control_msgs, which is not on the package index) for rclpy with the real rosidl of the Jazzy wheels
# (requirements-rclpy.txt) and installs it into the venv's own prefix, where rclpy already finds
# the wheels' packages: the ament index under VENV/share, the typesupport libraries under
# VENV/lib (on the library path the wheels' bootstrapper sets), the Python package in
# site-packages. No ROS source build; needs cmake and a C/C++ compiler (Debian).
#
#   tests/python/build_interfaces.sh [VENV]      (default: .venv-rclpy of the repository, as scripts/test.sh)
#
# The build tree is a cache (VENV/limbact_interfaces_build): nothing is rebuilt while the .msg
# files, the package files and this script's inputs are unchanged.
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
venv=$(cd "${1:-$repo/.venv-rclpy}" && pwd)
py=$venv/bin/python
fixups=$repo/tests/python/interfaces/wheel_fixups.cmake
command -v cmake >/dev/null || { echo "$0: cmake not found (Debian: apt-get install cmake)" >&2; exit 1; }
# the wheels' CMake files find their tools (rosidl, python) on PATH
export PATH=$venv/bin:$PATH
python_include=$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
numpy_include=$("$py" -c 'import numpy; print(numpy.get_include())')

# build NAME PACKAGE_DIR CHECK: generate, install, check with the Python line CHECK
build() {
    local name=$1 pkg=$2 check=$3
    local build=$venv/${name}_build
    local key
    key=$(find "$pkg" -type f \( -name '*.msg' -o -name '*.action' -o -name '*.srv' -o -name CMakeLists.txt -o -name package.xml \) | sort | xargs cat "$fixups" "$0" | sha256sum | cut -c1-16)
    if [ "$(cat "$build/.stamp" 2>/dev/null)" = "$key" ] && "$py" -c "$check" 2>/dev/null; then
        echo "$name: up to date ($key)"
        return 0
    fi
    rm -rf "$build"
    mkdir -p "$build"
    local start
    start=$(date +%s)
    if ! cmake -S "$pkg" -B "$build" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
            -DCMAKE_INSTALL_PREFIX="$venv" -DCMAKE_PREFIX_PATH="$venv" -DPython3_EXECUTABLE="$py" \
            -DCMAKE_PROJECT_INCLUDE="$fixups" -DLIMBACT_PYTHON_INCLUDE_DIR="$python_include" \
            -DLIMBACT_NUMPY_INCLUDE_DIR="$numpy_include" >"$build/configure.log" 2>&1; then
        cat "$build/configure.log" >&2
        exit 1
    fi
    if ! cmake --build "$build" -j "$(nproc)" >"$build/build.log" 2>&1 || ! cmake --install "$build" >"$build/install.log" 2>&1; then
        tail -n 60 "$build/build.log" "$build/install.log" >&2 2>/dev/null || true
        exit 1
    fi
    "$py" -c "$check"
    echo "$key" >"$build/.stamp"
    echo "$name: generated with rosidl and installed into $venv in $(( $(date +%s) - start )) s"
}

build limbact_interfaces "$repo/msgs/limbact_interfaces" \
    'from limbact_interfaces.msg import PositionReference; from rclpy.serialization import serialize_message; serialize_message(PositionReference())'
build control_msgs "$repo/tests/python/interfaces/control_msgs" \
    'from control_msgs.action import FollowJointTrajectory; from rclpy.serialization import serialize_message; serialize_message(FollowJointTrajectory.Goal())'
