"""The environment of a limbact rclpy test, set before rclpy is imported.

The Jazzy wheels need nothing else: their `ros_wheels_bootstrapper` .pth re-executes the venv's
Python with LD_LIBRARY_PATH naming VENV/lib and the wheels' `ros_*.libs`, and their
ament_index_python looks in the venv's prefix (VENV/share/ament_index) when AMENT_PREFIX_PATH is
unset. `build_interfaces.sh` installs limbact_interfaces into that same prefix.
"""

from __future__ import annotations

import os
import sys

DOMAIN_ID = int(os.environ.get("LIMBACT_TEST_DOMAIN_ID", "24"))


def in_loopback_namespace() -> bool:
    try:
        return sorted(os.listdir("/sys/class/net")) == ["lo"]
    except OSError:
        return False


def configure() -> None:
    # Jazzy's default middleware; said explicitly so that a user's RMW_IMPLEMENTATION cannot swap it
    os.environ["RMW_IMPLEMENTATION"] = os.environ.get("LIMBACT_TEST_RMW", "rmw_fastrtps_cpp")
    os.environ["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    # deprecated in Jazzy; with it set rcl ignores ROS_AUTOMATIC_DISCOVERY_RANGE and warns
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    if not os.environ.get("_ROS_WHEELS_BOOTSTRAP_COMPLETE") and "rclpy" not in sys.modules:
        # not started through the venv's python (whose .pth sets the library path)
        sys.stderr.write("limbact_testing: run with the venv's python (.venv/bin/python -m pytest ...)\n")


configure()
