"""What every node offers, as a user's rclpy sees it: the expected interface of each node, and the
graphs the interface tests start (one group at a time, so that the 2-core machine runs few 1 kHz
loops at once)."""

from __future__ import annotations

from dataclasses import dataclass, field

from limbact_testing.processes import LIFECYCLE_NODES, Graph

STATE, COMMAND, DIAG, ROSOUT, EVENTS, TRANSITION = "state", "command", "diagnostics", "rosout", "events", "transition"

JS, FP = "sensor_msgs/msg/JointState", "sensor_msgs/msg/FluidPressure"
LI = "limbact_interfaces/msg/"
COMMON_PUB = {"/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", DIAG), "/rosout": ("rcl_interfaces/msg/Log", ROSOUT),
              "/parameter_events": ("rcl_interfaces/msg/ParameterEvent", EVENTS)}
PLANT_PUB = {"joint_states": (JS, STATE), "chamber_a/pressure": (FP, STATE), "chamber_b/pressure": (FP, STATE),
             "supply/pressure": (FP, STATE), "hydraulic_state": (LI + "HydraulicState", STATE),
             "~/transition_event": ("lifecycle_msgs/msg/TransitionEvent", TRANSITION)}


@dataclass
class Spec:
    exe: str
    pubs: dict  # relative name → (type, kind)
    subs: dict  # relative name → type
    # streams a running (realtime, unconnected) node publishes periodically, with the nominal rate
    periodic: dict = field(default_factory=dict)
    # services beyond the parameter, lifecycle and reset services: relative name → type
    services: dict = field(default_factory=dict)

    @property
    def lifecycle(self) -> bool:
        return self.exe in LIFECYCLE_NODES


SPECS = {
    "plant_sim": Spec("plant_sim", {**PLANT_PUB, "interaction_torque": (LI + "InteractionTorque", STATE),
                                    "arm_state": (LI + "ArmState", STATE), **COMMON_PUB},
                      {"valve_command": LI + "ValveCommand", "estop": "std_msgs/msg/Bool"},
                      {"joint_states": 1000.0, "hydraulic_state": 1000.0, "chamber_a/pressure": 1000.0}),
    "joint_driver": Spec("joint_driver", {**PLANT_PUB, **COMMON_PUB},
                         {"valve_command": LI + "ValveCommand", "estop": "std_msgs/msg/Bool"},
                         {"joint_states": 1000.0, "hydraulic_state": 1000.0}),
    "torque_controller": Spec("torque_controller", {"valve_command": (LI + "ValveCommand", COMMAND),
                                                    "~/state": (LI + "TorqueControllerState", STATE), **COMMON_PUB},
                              {"joint_states": JS, "chamber_a/pressure": FP, "chamber_b/pressure": FP,
                               "torque_reference": LI + "TorqueReference", "estop": "std_msgs/msg/Bool"},
                              {"~/state": 1000.0}),
    "position_controller": Spec("position_controller", {"torque_reference": (LI + "TorqueReference", COMMAND),
                                                        "valve_command": (LI + "ValveCommand", COMMAND),
                                                        "~/state": (LI + "PositionControllerState", STATE),
                                                        "~/controller_state": ("control_msgs/msg/JointTrajectoryControllerState",
                                                                               STATE), **COMMON_PUB},
                                {"joint_states": JS, "position_reference": LI + "PositionReference",
                                 "estop": "std_msgs/msg/Bool", "~/joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
                                 "~/joint_commands": JS}, {"~/state": 1000.0, "~/controller_state": 50.0},
                                # the joint trajectory controller side (decision 0024)
                                {"~/follow_joint_trajectory/_action/send_goal": "control_msgs/action/FollowJointTrajectory_SendGoal",
                                 "~/follow_joint_trajectory/_action/cancel_goal": "action_msgs/srv/CancelGoal",
                                 "~/follow_joint_trajectory/_action/get_result": "control_msgs/action/FollowJointTrajectory_GetResult",
                                 "~/query_state": "control_msgs/srv/QueryTrajectoryState"}),
    "diagnostic_controller": Spec("diagnostic_controller", {"valve_command": (LI + "ValveCommand", COMMAND),
                                                            "~/state": (LI + "DiagnosticControllerState", STATE),
                                                            **COMMON_PUB},
                                  {"joint_states": JS, "chamber_a/pressure": FP, "chamber_b/pressure": FP,
                                   "interaction_torque": LI + "InteractionTorque",
                                   "diagnostic_command": LI + "DiagnosticCommand", "estop": "std_msgs/msg/Bool"}),
}
# inside limbact_container the loop topics between hosted nodes go in-process (decision 0017): a
# hosted node's DDS subscriptions to them may be absent; its publishers and services are all there
CONTAINER_HOSTED = ("plant_sim", "torque_controller", "position_controller")


def resolve(rel: str, fqn: str) -> str:
    ns = fqn.rsplit("/", 1)[0]
    if rel.startswith("/"):
        return rel
    if rel.startswith("~/"):
        return f"{fqn}/{rel[2:]}"
    return f"{ns}/{rel}"


@dataclass
class Hosted:
    fqn: str
    spec: Spec
    in_container: bool = False


def start_group(g: Graph, group: str) -> list[Hosted]:
    """Starts one group of nodes; returns the nodes to check."""
    rt = {"time_mode": "realtime"}
    if group == "loop":
        g.loop("/rt", "realtime")
        return [Hosted(f"/rt/{n}", SPECS[n]) for n in ("plant_sim", "torque_controller", "position_controller")]
    if group == "diagnostic":
        g.node("plant_sim", "/dg", {**rt, "mechanics": "rigid", "load": "arm"})
        g.node("diagnostic_controller", "/dg", rt)
        return [Hosted("/dg/diagnostic_controller", SPECS["diagnostic_controller"])]
    if group == "container":
        g.container(CONTAINER_HOSTED, "/ct", rt)
        return [Hosted(f"/ct/{n}", SPECS[n], True) for n in CONTAINER_HOSTED]
    if group == "driver":
        g.emulated_driver("/drv")
        return [Hosted("/drv/joint_driver", SPECS["joint_driver"])]
    raise ValueError(group)


GROUPS = ("loop", "diagnostic", "container", "driver")
