<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>exo_motion_predictor</name>
  <version>0.1.0</version>
  <description>Predicts how a person lifts a load while wearing a modular waist/knee exoskeleton, by optimisation on a 55-DOF body model, and hands the torque profiles to the exoskeleton controller. The predictor core is plain Python (NumPy, CasADi, SciPy) and runs without ROS.</description>
  <maintainer email="maintainers@exo-motion-predictor.dev">Exo Motion Predictor maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Core (also installable with plain pip, no ROS needed). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- CasADi has no rosdep key in Jazzy; it is installed from PyPI (see requirements.txt), as is rosbags
       (the rosbag2 MCAP writer of recording.py). -->

  <!-- ROS side. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>exo_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/exo_suite.launch.py (not on the package index; exo-suite replaces it there). -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
