"""Launch the SIL graph: plant, controller, actuator and (optionally) the MCAP recorder.

For users with a full ROS 2 install (Jazzy or Kilted)::

    ros2 launch sub_autopilot sil.launch.py                      # lockstep, nonlinear plant, 20 kt
    ros2 launch sub_autopilot sil.launch.py time_mode:=realtime plant:=linear speed_kt:=10.0
    sub-order --heading-deg 10 --depth-ft 130                    # then give the orders

Each node reads ``config/params/<node>.yaml`` from the package share directory; the
arguments below override a few parameters.  In lockstep mode the plant starts simulated
time once the controller, the actuator (and the recorder, with ``record:=true``) are
matched, and runs as fast as the graph allows; give the orders first (they are
transient-local) or set ``duration_s`` to stop.  ``sub-sil run`` does all of this (and the
analysis) without ``ros2 launch``.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    share = get_package_share_directory('sub_autopilot')
    params = os.path.join(share, 'config', 'params')

    def arg(name):
        return LaunchConfiguration(name).perform(context)

    mode = arg('time_mode')
    record = arg('record').lower() in ('1', 'true', 'yes')
    sim = mode == 'lockstep'
    extra = 1 if record else 0
    duration = float(arg('duration_s'))
    common = {'time_mode': mode, 'use_sim_time': sim}
    nodes = [
        Node(package='sub_autopilot', executable='actuator_node', name='actuator', output='screen',
             parameters=[os.path.join(params, 'actuator.yaml'),
                         dict(common, lockstep_wait_subscribers=2 + extra, duration_s=duration)]),
        Node(package='sub_autopilot', executable='controller_node', name='controller', output='screen',
             parameters=[os.path.join(params, 'controller.yaml'),
                         dict(common, lockstep_wait_subscribers=1 + extra, duration_s=duration)]),
        Node(package='sub_autopilot', executable='plant_node', name='plant', output='screen',
             parameters=[os.path.join(params, 'plant.yaml'),
                         dict(common, plant=arg('plant'), speed_kt=float(arg('speed_kt')), duration_s=duration,
                              lockstep_wait_measurement_subscribers=1 + extra,
                              lockstep_wait_state_subscribers=1 + extra)]),
    ]
    if record:
        nodes.insert(0, Node(package='sub_autopilot', executable='recorder_node', name='recorder', output='screen',
                             parameters=[os.path.join(params, 'recorder.yaml'),
                                         {'use_sim_time': sim, 'bag_dir': arg('bag_dir')}]))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('time_mode', default_value='lockstep', description='lockstep or realtime'),
        DeclareLaunchArgument('plant', default_value='nonlinear', description='nonlinear or linear'),
        DeclareLaunchArgument('speed_kt', default_value='20.0', description='initial speed, kt (5..30)'),
        DeclareLaunchArgument('duration_s', default_value='0.0',
                              description='lockstep: stop after this simulated time, s (0: never)'),
        DeclareLaunchArgument('record', default_value='true', description='start the MCAP recorder'),
        DeclareLaunchArgument('bag_dir', default_value='bags', description='directory of the bag'),
        OpaqueFunction(function=_nodes),
    ])
