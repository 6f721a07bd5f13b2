"""limbact_testing: test the limbact nodes from real rclpy (ROS 2 Jazzy wheels, Fast DDS).

- `processes.Graph` starts the Rust nodes (one node, the three-node loop, the container, the
  EtherCAT joint driver on the emulated segment) as child processes in the caller's namespace;
- `ros.RosSession` is one rclpy node spinning in a background thread, with the helpers a test
  needs: wait for a node and its services, call a service, the parameter and lifecycle services,
  collect N samples, publish references;
- `fixtures` holds the pytest fixtures (`ros`, `graph`, `plant`, `realtime_loop`,
  `lockstep_loop`, `container`, `driver`); a suite's conftest.py imports them.

`env` must be imported before rclpy: it checks for a loopback-only network namespace and sets
the middleware environment (decision 0020).
"""

from . import env  # noqa: F401  (sets the environment before rclpy loads)
