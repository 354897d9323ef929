"""Launch the SIL graph: plant, controller, actuator and (optionally) the MCAP recorder, as managed nodes.

For users with a full ROS 2 install (Jazzy or Kilted)::

    ros2 launch sub_autopilot sil.launch.py                         # real time, nonlinear plant, 20 kt
    ros2 launch sub_autopilot sil.launch.py time_mode:=lockstep duration_s:=300.0
    ros2 launch sub_autopilot sil.launch.py plant:=linear speed_kt:=10.0 record:=false
    sub-order --heading-deg 10 --depth-ft 130                       # then give the orders

Each node reads ``config/params/<node>.yaml`` from the package share directory; the
arguments below override a few parameters.  The nodes are ``launch_ros`` LifecycleNodes
brought up one after the other by event handlers, each configured once the previous one is
active and activated once configured: recorder, actuator, controller, plant.  The plant
comes last: activating it starts simulated time (lockstep) or its wall timer (realtime).
A shipped parameter file that is missing, malformed or names an unknown parameter or a
value of the wrong type stops the launch before any node starts: one line on stderr, exit 2.
A node whose ``configure`` fails later (an unwritable bag, a missing design record) logs the
reason in one line and the launch shuts the graph down (``ros2 launch`` then exits 0: launch
has no action that sets its exit code; ``sub-sil run`` exits 2).  The default is real time, the interactive use;
``time_mode:=lockstep`` runs as fast as the graph allows, so give the orders first (they are
transient-local) and set ``duration_s``.  ``sub-sil run`` does all of this (and the analysis)
without ``ros2 launch``.
"""

import os
import sys

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition


def _change(node, transition_id):
    return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node), transition_id=transition_id))


def _check_params(params, names):
    """Each node's parameter file read and checked as the node will: one line and exit 2
    before any node starts (sub_autopilot.nodes.config)."""
    from sub_autopilot.errors import ConfigError
    from sub_autopilot.nodes.config import check_params_file

    for name in names:
        try:
            check_params_file(os.path.join(params, f'{name}.yaml'), name)
        except ConfigError as exc:
            print(f'sil.launch.py: {exc}', file=sys.stderr)
            raise SystemExit(2) from None


def _nodes(context):
    share = get_package_share_directory('sub_autopilot')
    params = os.path.join(share, 'config', 'params')

    def arg(name):
        return LaunchConfiguration(name).perform(context)

    mode = arg('time_mode')
    record = arg('record').lower() in ('1', 'true', 'yes')
    sim = mode == 'lockstep'
    duration = float(arg('duration_s'))
    common = {'time_mode': mode, 'use_sim_time': sim}

    names = []  # the nodes' names, in the order of the chain

    def node(name, extra):
        names.append(name)
        return LifecycleNode(
            package='sub_autopilot',
            executable=f'{name}_node',
            name=name,
            namespace='',
            output='screen',
            parameters=[os.path.join(params, f'{name}.yaml'), extra],
        )

    chain = []
    if record:
        chain.append(
            node(
                'recorder',
                {
                    'use_sim_time': sim,
                    'bag_dir': arg('bag_dir'),
                    'max_bag_size_mb': float(arg('max_bag_size_mb')),
                    'foxglove_port': int(arg('foxglove_port')),
                },
            )
        )
    chain += [
        node('actuator', dict(common, duration_s=duration)),
        node('controller', dict(common, duration_s=duration)),
        node('plant', dict(common, plant=arg('plant'), speed_kt=float(arg('speed_kt')), duration_s=duration)),
    ]
    _check_params(params, names)
    actions = list(chain)
    for i, (n, name) in enumerate(zip(chain, names)):
        # configure failed (the node says why, on its log and /diagnostics) -> stop the graph
        actions.append(
            RegisterEventHandler(
                OnStateTransition(
                    target_lifecycle_node=n,
                    start_state='configuring',
                    goal_state='unconfigured',
                    entities=[
                        LogInfo(msg=f'{name}: configure failed (its log says why); stopping the graph'),
                        Shutdown(reason=f'{name} failed to configure'),
                    ],
                )
            )
        )
        # configured -> activate it
        actions.append(
            RegisterEventHandler(
                OnStateTransition(
                    target_lifecycle_node=n,
                    start_state='configuring',
                    goal_state='inactive',
                    entities=[_change(n, Transition.TRANSITION_ACTIVATE)],
                )
            )
        )
        if i + 1 < len(chain):
            # active -> configure the next one
            actions.append(
                RegisterEventHandler(
                    OnStateTransition(
                        target_lifecycle_node=n,
                        start_state='activating',
                        goal_state='active',
                        entities=[_change(chain[i + 1], Transition.TRANSITION_CONFIGURE)],
                    )
                )
            )
    actions.append(_change(chain[0], Transition.TRANSITION_CONFIGURE))
    return actions


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'time_mode',
                default_value='realtime',
                description='realtime (wall clock, the default) or lockstep (simulated time, '
                'as fast as the graph allows)',
            ),
            DeclareLaunchArgument('plant', default_value='nonlinear', description='nonlinear or linear'),
            DeclareLaunchArgument('speed_kt', default_value='20.0', description='initial speed, kt (5..30)'),
            DeclareLaunchArgument(
                'duration_s',
                default_value='0.0',
                description='lockstep: stop stepping after this simulated time, s (0: never)',
            ),
            DeclareLaunchArgument('record', default_value='true', description='start the MCAP recorder'),
            DeclareLaunchArgument('bag_dir', default_value='bags', description='directory of the bag'),
            DeclareLaunchArgument(
                'max_bag_size_mb',
                default_value='100.0',
                description='the recorder stops writing (and says so) at this bag size, MB',
            ),
            DeclareLaunchArgument(
                'foxglove_port',
                default_value='-1',
                description='live view: the recorder streams every topic over the Foxglove WebSocket '
                'protocol on this port (docs/foxglove.md; -1: off; needs record:=true)',
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
