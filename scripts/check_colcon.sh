#!/usr/bin/env bash
# CI step (called by scripts/test.sh; SKIP_COLCON=1 skips it): the node crates build as ROS 2
# packages. Installs colcon (PyPI, into the project venv .venv) and cargo-ament-build (through
# cargo, once), runs `colcon build` of the ament_cargo node packages into a temporary directory and
# checks what a ROS user's `ros2 run` needs: the executables under install/<pkg>/lib/<pkg>/ and the
# ament index marker install/<pkg>/share/ament_index/resource_index/packages/<pkg>.
#
# Why the options below: docs/decisions/0006-colcon-ament-cargo.md.
#   - --packages-ignore limbact_interfaces: colcon sees msgs/limbact_interfaces (ament_cmake +
#     rosidl, needs a ROS installation, which CI does not have). The nodes only exec_depend on it,
#     but colcon would still require a workspace dependency to be in install/; "ignore" makes it
#     as if it were not in the workspace (an unresolved run dependency, like sensor_msgs here).
#   - --packages-select: colcon also sees every library crate of the Cargo workspace (plain
#     `cargo` packages, not ROS packages); the nodes build them through cargo path dependencies.
#   - build/<pkg> -> the workspace's cargo target dir: colcon-ros-cargo hard-codes
#     `--target-dir build/<pkg>` (CARGO_TARGET_DIR is overridden, a second --target-dir is refused),
#     which would compile ros2-client once per package. The symlink lets every package reuse the
#     release artefacts `cargo build --release --workspace` has just made.
#   - --executor sequential: the packages share that target dir (and colcon's helper files in it).
#   - --cargo-args: see cargo_args below.
#
# KEEP_COLCON_DIR=1 keeps the temporary directory and prints its path.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
cd "$repo"

colcon_pins=(colcon-common-extensions==0.3.0 colcon-cargo==0.2.0 colcon-ros-cargo==0.2.0)
ament_build_version=0.1.11
packages=(plant_sim torque_controller position_controller diagnostic_controller)
# The cargo selection of scripts/build.sh (scripts/test.sh step 1; decision 0019), so each
# package's `cargo build` resolves the same features and finds everything fresh in the target dir. A ROS user's plain `--cargo-args --release`
# resolves features per package and compiles most dependencies once more (measured: 3 min 23 s for
# the four packages here); LIMBACT_COLCON_CARGO_ARGS="--release --locked" runs exactly that.
read -r -a cargo_args <<< "${LIMBACT_COLCON_CARGO_ARGS:---release --locked --workspace --bins --examples}"
[ -f nodes/scenario/package.xml ] && packages+=(scenario)

start=$(date +%s)
echo "== colcon: tools"
if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
# constrained by the harness requirements, so both share one venv without re-installing pytest
.venv/bin/python -m pip install --quiet --disable-pip-version-check -c tests/python/requirements.txt "${colcon_pins[@]}"

cargo_bin="${CARGO_HOME:-$HOME/.cargo}/bin"
if cargo install --list 2>/dev/null | grep -q "^cargo-ament-build v$ament_build_version:"; then
    echo "cargo-ament-build $ament_build_version already installed in $cargo_bin"
else
    # its own target dir, so a CARGO_TARGET_DIR of the workspace is not touched
    install_target="${TMPDIR:-/tmp}/cargo-ament-build-target"
    cargo install --quiet --locked --version "$ament_build_version" \
        --target-dir "$install_target" cargo-ament-build
    rm -rf "$install_target"
fi
# cargo's own copy first (the colcon-ros-cargo wheel also ships one in .venv/bin)
export PATH="$cargo_bin:$repo/.venv/bin:$PATH"
cargo ament-build --help >/dev/null
# colcon reads `cargo metadata` as lines of at most 64 KiB; this workspace's metadata is one longer
# line, so colcon gets it indented (scripts/cargo_for_colcon.sh; a ROS user's colcon build needs the
# same: CARGO_COMMAND=scripts/cargo_for_colcon.sh)
LIMBACT_REAL_CARGO=$(command -v cargo)
export LIMBACT_REAL_CARGO CARGO_COMMAND="$repo/scripts/cargo_for_colcon.sh"
tools_done=$(date +%s)

target_dir=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
work=$(mktemp -d "${TMPDIR:-/tmp}/limbact-colcon.XXXXXX")
if [ "${KEEP_COLCON_DIR:-0}" = 1 ]; then
    echo "colcon workspace kept in $work"
else
    trap 'rm -rf "$work"' EXIT
fi
mkdir -p "$work/build"
for p in "${packages[@]}"; do
    ln -s "$target_dir" "$work/build/$p"
done

echo "== colcon build ${packages[*]} (target dir $target_dir)"
# run from $work: colcon-ros-cargo writes .cargo/config.toml into the current directory
(
    cd "$work"
    colcon --log-base "$work/log" build \
        --base-paths "$repo" \
        --build-base "$work/build" --install-base "$work/install" \
        --packages-ignore limbact_interfaces --packages-select "${packages[@]}" \
        --executor sequential --event-handlers console_direct- summary+ \
        --cargo-args "${cargo_args[@]}"
) || {
    echo "colcon build failed; logs:" >&2
    find "$work/log" -name 'stderr.log' -size +0 -exec sh -c 'echo "--- $1"; tail -n 40 "$1"' _ {} \; >&2
    exit 1
}
build_done=$(date +%s)

echo "== colcon: installed files"
fail=0
check() {
    if [ -e "$1" ]; then
        echo "ok   ${1#"$work"/}"
    else
        echo "MISSING ${1#"$work"/}" >&2
        fail=1
    fi
}
for p in "${packages[@]}"; do
    exe="$work/install/$p/lib/$p/$p"
    check "$exe"
    if [ -e "$exe" ] && [ ! -x "$exe" ]; then
        echo "NOT EXECUTABLE ${exe#"$work"/}" >&2
        fail=1
    fi
    check "$work/install/$p/share/ament_index/resource_index/packages/$p"
    check "$work/install/$p/share/$p/package.xml"
    # what `ros2 run` / ament_index find through AMENT_PREFIX_PATH after sourcing setup.bash
    check "$work/install/$p/share/$p/hook/ament_prefix_path.dsv"
done
check "$work/install/setup.bash"
# the installed file is a native executable (not run: a node starts DDS, which needs a netns)
if [ "$(head -c 4 "$work/install/plant_sim/lib/plant_sim/plant_sim" | od -An -c | tr -d ' ')" != '177ELF' ]; then
    echo "install/plant_sim/lib/plant_sim/plant_sim is not an ELF executable" >&2
    fail=1
fi
end=$(date +%s)
echo "colcon step: tools $((tools_done - start)) s, colcon build $((build_done - tools_done)) s, total $((end - start)) s"
exit "$fail"
