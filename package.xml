<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sub_autopilot</name>
  <version>0.1.0</version>
  <description>
    Software-in-the-loop depth-and-heading autopilot for a submarine, reproducing
    Milliken's 1984 MIT thesis: nonlinear plant, LQG/LTR gain-scheduled model-based
    compensator, actuator model, orders, MCAP recording and analysis.
    Holds the Python packages sub_sim (vehicle) and sub_autopilot (design, nodes,
    SIL runner, analysis).
  </description>
  <maintainer email="sub-autopilot@users.noreply.github.com">sub_autopilot maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <!-- ROS runtime -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <!-- Optional at run time: the plant publishes /tf only where tf2_msgs is importable
       (it has no pip wheel; every apt ROS 2 install has it). -->
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>sub_interfaces</exec_depend>
  <!-- For `ros2 launch sub_autopilot sil.launch.py` on a full ROS 2 install. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python libraries of the cores.  python-control, slycot, mcap and
       mcap-ros2-support have no rosdep key on every distribution: install them with
       `pip install -r requirements/core.txt` (see docs/ros.md). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
