"""Starts the limbact node graph of one joint: plant_sim, torque_controller, position_controller
(and, on request, the scenario node that runs the experiment matrix on it).

For users with ROS 2 installed and the packages built by colcon (docs/running-the-graph.md):

    ros2 launch scripts/limbact.launch.py
    ros2 launch scripts/limbact.launch.py namespace:=/shoulder params_dir:=/path/to/shoulder/params
    ros2 launch scripts/limbact.launch.py time_mode:=realtime torque_mode:=seha_pi position_mode:=seha_cascade
    ros2 launch scripts/limbact.launch.py scenario:=true scenario_out:=/tmp/limbact-results scenario_args:=--quick
    ros2 launch scripts/limbact.launch.py actuator:=joint_driver interface:=enp3s0 time_mode:=realtime
    ros2 launch scripts/limbact.launch.py container:=true
    ros2 launch scripts/limbact.launch.py ordered:=true

container:=true starts the nodes in one limbact_container process (the loop topics between them
in-process, every topic still on DDS, each node still its own ROS 2 node with its own name,
parameters and services); with actuator:=joint_driver it hosts the two controllers and the driver
stays a process of its own. The default is separate processes (docs/decisions/0017-container.md).

actuator:=joint_driver starts the EtherCAT hardware driver (params/joint_driver.yaml, the bus on the
network interface `interface`) instead of plant_sim, with the same topics and services, so the
controllers and the scenario run unchanged; the driver runs in realtime only, so it needs
time_mode:=realtime (the launch refuses lockstep with it). docs/ethercat.md.

Each node reads its file params/<node>.yaml (keys `/**/<node>`, so any namespace matches); the
launch arguments time_mode, torque_mode and position_mode override the files' values. Topics are
relative, so everything lives under the namespace (/elbow/joint_states, …) except /clock,
/diagnostics, /rosout and /parameter_events. Two joints: launch twice with different namespaces.

ordered:=true is an ordered bring-up: every node of the joint starts with autostart:=false
(unconfigured, answering nothing), then `ros2 lifecycle set` configures all of them (actuator,
torque loop, position loop) and then activates all of them, each step once the previous one has
succeeded; a step that fails ends the launch. Every node is a managed node (REP-2005), so a
lifecycle manager can do the same (docs/decisions/0019-shutdown-lifecycle-one-build.md).

Ctrl-C (SIGINT) or SIGTERM ends every node cleanly: the controllers send their last safe output,
the actuator goes to its safe state, each node publishes its lifecycle `shutdown` transition and
exits with status 0 (`ros2 launch`: "process has finished cleanly").

keystore:=DIR runs every node secured (DDS Security, ROS_SECURITY_STRATEGY=Enforce) with its enclave
<namespace>/<node> of the SROS2 keystore DIR made by scripts/keystore.sh (README "Running secured");
each node gets its --enclave always, which nodes ignore while security is off.

With scenario:=true the scenario node runs the experiment matrix (it sets modes and gains through
the parameter services itself), writes its results folder and then ends the launch.
"""

import os
import shlex

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, ExecuteProcess, OpaqueFunction,
                            RegisterEventHandler, SetEnvironmentVariable, Shutdown, TimerAction)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node

# scripts/ and params/ are siblings in the repository
DEFAULT_PARAMS_DIR = os.path.normpath(
    os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'params'))

TIME_MODES = ['lockstep', 'realtime']
ACTUATORS = ['plant_sim', 'joint_driver']
TORQUE_MODES = ['seha_pi', 'mb', 'mb_feedforward']
POSITION_MODES = ['seha_pi', 'seha_cascade', 'mb_cascade', 'mb_trajectory']


def bring_up_order(names):
    """The ordered bring-up's steps: configure every node in `names` (in that order), then
    activate every one of them."""
    return [(name, transition) for transition in ('configure', 'activate') for name in names]


def autostart(context):
    """The nodes' autostart: false for the ordered bring-up (the launch file drives them)."""
    return LaunchConfiguration('ordered').perform(context) != 'true'


def ordered_bring_up(context, names):
    """`ros2 lifecycle set` for each step of bring_up_order(names), one after the other; each
    step retries until the node is discovered (10 s), a step that fails ends the launch."""
    namespace = LaunchConfiguration('namespace').perform(context).rstrip('/')
    steps = []
    for name, transition in bring_up_order(names):
        node = f'{namespace}/{name}'
        script = (f'for i in $(seq 50); do ros2 lifecycle set {node} {transition} && exit 0; '
                  f'sleep 0.2; done; echo "{transition} {node} failed" >&2; exit 1')
        steps.append(ExecuteProcess(cmd=['sh', '-c', script], name=f'{transition}_{name}',
                                    output='screen'))

    def then(step):
        return lambda event, _context: (
            [step] if event.returncode == 0
            else [Shutdown(reason=f'ordered bring-up: {event.action.name} failed')])

    actions = [TimerAction(period=1.0, actions=[steps[0]])]
    for previous, step in zip(steps, steps[1:]):
        actions.append(RegisterEventHandler(OnProcessExit(target_action=previous,
                                                          on_exit=then(step))))
    return actions


def params_file(node_name):
    """The parameter file of one node, in the params_dir launch argument."""
    return PathJoinSubstitution([LaunchConfiguration('params_dir'), node_name + '.yaml'])


def enclave(node_name):
    """--enclave <namespace>/<node>: the node's enclave of the keystore (used with keystore:=DIR)."""
    return ['--enclave', [LaunchConfiguration('namespace'), '/' + node_name]]


def secure_env():
    """keystore:=DIR: ROS_SECURITY_* for every process of the launch."""
    on = IfCondition(PythonExpression(["'", LaunchConfiguration('keystore'), "' != ''"]))
    return [SetEnvironmentVariable('ROS_SECURITY_ENABLE', 'true', condition=on),
            SetEnvironmentVariable('ROS_SECURITY_STRATEGY', 'Enforce', condition=on),
            SetEnvironmentVariable('ROS_SECURITY_KEYSTORE', LaunchConfiguration('keystore'),
                                   condition=on)]


def scenario_node(context):
    """The scenario node; scenario_args is split like a shell command line."""
    extra = shlex.split(LaunchConfiguration('scenario_args').perform(context))
    return [Node(
        package='scenario', executable='scenario', name='scenario',
        namespace=LaunchConfiguration('namespace'), output='screen',
        arguments=['--out', LaunchConfiguration('scenario_out'),
                   '--params', params_file('plant_sim'),
                   '--params', params_file('torque_controller'),
                   '--params', params_file('position_controller')] + extra,
        parameters=[{'time_mode': LaunchConfiguration('time_mode')}],
        ros_arguments=enclave('scenario'),
        on_exit=Shutdown(reason='scenario finished'))]


def container_node(context, hosted):
    """limbact_container hosting `hosted`: each node takes its section of its parameter file; the
    modes go to one node each (a `node:` prefix), time_mode to all."""
    files = {'plant_sim': params_file('plant_sim'),
             'torque_controller': params_file('torque_controller'),
             'position_controller': params_file('position_controller')}
    return Node(
        package='limbact_container', executable='limbact_container',
        namespace=LaunchConfiguration('namespace'), output='screen',
        arguments=['--nodes', ','.join(hosted)],
        parameters=[files[n] for n in hosted]
        + [{'time_mode': LaunchConfiguration('time_mode')}],
        ros_arguments=['-p', ['torque_controller:mode:=', LaunchConfiguration('torque_mode')],
                       '-p', ['position_controller:mode:=', LaunchConfiguration('position_mode')],
                       '-p', f'autostart:={str(autostart(context)).lower()}']
        + enclave('limbact_container'))


def loop_nodes(context):
    """The actuator and the two controllers: separate processes, or the container; with
    ordered:=true, and the ordered bring-up of all three."""
    controllers = ['torque_controller', 'position_controller']
    actuator = LaunchConfiguration('actuator').perform(context)
    if LaunchConfiguration('container').perform(context) != 'true':
        nodes = actuator_node(context) + controller_nodes(context)
    elif actuator == 'joint_driver':
        nodes = actuator_node(context) + [container_node(context, controllers)]
    else:
        nodes = [container_node(context, ['plant_sim'] + controllers)]
    if autostart(context):
        return nodes
    return nodes + ordered_bring_up(context, [actuator] + controllers)


def controller_nodes(context):
    namespace = LaunchConfiguration('namespace')
    time_mode = LaunchConfiguration('time_mode')
    start = autostart(context)
    return [
        Node(
            package='torque_controller', executable='torque_controller', name='torque_controller',
            namespace=namespace, output='screen',
            parameters=[params_file('torque_controller'),
                        {'time_mode': time_mode, 'mode': LaunchConfiguration('torque_mode'),
                         'autostart': start}],
            ros_arguments=enclave('torque_controller')),
        Node(
            package='position_controller', executable='position_controller',
            name='position_controller', namespace=namespace, output='screen',
            parameters=[params_file('position_controller'),
                        {'time_mode': time_mode, 'mode': LaunchConfiguration('position_mode'),
                         'autostart': start}],
            ros_arguments=enclave('position_controller')),
    ]


def actuator_node(context):
    """plant_sim, or joint_driver on the EtherCAT segment (realtime only)."""
    namespace = LaunchConfiguration('namespace')
    time_mode = LaunchConfiguration('time_mode')
    if LaunchConfiguration('actuator').perform(context) == 'joint_driver':
        if time_mode.perform(context) != 'realtime':
            raise RuntimeError('actuator:=joint_driver runs in realtime only: add time_mode:=realtime')
        return [Node(
            package='joint_driver', executable='joint_driver', name='joint_driver',
            namespace=namespace, output='screen',
            # launch_ros passes the file as --params-file: joint_driver reads its bus layout (the
            # read-only bus.* group) from it before the node starts
            parameters=[params_file('joint_driver'),
                        {'interface': LaunchConfiguration('interface'),
                         'autostart': autostart(context)}],
            ros_arguments=enclave('joint_driver'))]
    return [Node(
        package='plant_sim', executable='plant_sim', name='plant_sim',
        namespace=namespace, output='screen',
        parameters=[params_file('plant_sim'),
                    {'time_mode': time_mode, 'autostart': autostart(context)}],
        ros_arguments=enclave('plant_sim'))]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument(
            'namespace', default_value='/elbow',
            description='namespace of the joint (e.g. /elbow, /shoulder)'),
        DeclareLaunchArgument(
            'params_dir', default_value=DEFAULT_PARAMS_DIR,
            description='folder with plant_sim.yaml, torque_controller.yaml, position_controller.yaml'),
        DeclareLaunchArgument(
            'time_mode', default_value='lockstep', choices=TIME_MODES,
            description='lockstep: the plant steps the graph, publishes /clock, deterministic; '
                        'realtime: the plant ticks on the wall clock at 1/period_s'),
        DeclareLaunchArgument(
            'actuator', default_value='plant_sim', choices=ACTUATORS,
            description='plant_sim (the simulated elbow) or joint_driver (the real elbow over '
                        'EtherCAT; needs time_mode:=realtime, CAP_NET_RAW and the interface)'),
        DeclareLaunchArgument(
            'interface', default_value='eth0',
            description='actuator:=joint_driver: the network interface of the EtherCAT segment'),
        DeclareLaunchArgument(
            'torque_mode', default_value='mb', choices=TORQUE_MODES,
            description='torque_controller mode (the value in params/torque_controller.yaml)'),
        DeclareLaunchArgument(
            'position_mode', default_value='mb_cascade', choices=POSITION_MODES,
            description='position_controller mode (the value in params/position_controller.yaml)'),
        DeclareLaunchArgument(
            'container', default_value='false', choices=['true', 'false'],
            description='true: the actuator and the controllers as nodes of one limbact_container '
                        'process (loop topics in-process); false: one process per node'),
        DeclareLaunchArgument(
            'ordered', default_value='false', choices=['true', 'false'],
            description='true: the nodes start unconfigured (autostart:=false); the launch file '
                        'configures all of them, then activates all of them (ros2 lifecycle set)'),
        DeclareLaunchArgument(
            'scenario', default_value='false', choices=['true', 'false'],
            description='also start the scenario node (runs the experiment matrix, then ends the launch)'),
        DeclareLaunchArgument(
            'scenario_out', default_value='results/scenario',
            description='results folder of the scenario node'),
        DeclareLaunchArgument(
            'scenario_args', default_value='',
            description='further scenario options, e.g. "--quick" or "--only T-MB-50,P-MB-50" '
                        '(empty: the whole matrix)'),

        DeclareLaunchArgument(
            'keystore', default_value='',
            description='an SROS2 keystore (scripts/keystore.sh create DIR): every node secured with '
                        'its enclave <namespace>/<node>, strategy Enforce; empty: unsecured'),
        *secure_env(),

        OpaqueFunction(function=loop_nodes),
        OpaqueFunction(function=scenario_node,
                       condition=IfCondition(LaunchConfiguration('scenario'))),
    ])
