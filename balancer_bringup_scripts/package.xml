<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>balancer_bringup_scripts</name>
  <version>0.1.0</version>
  <description>Python bringup of the 2D balancer (replaces launch files): scenarios, offline simulator, MCAP recording, metrics, plots and bag tools.</description>
  <maintainer email="maintainers@balancer.invalid">2D balancer maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>balancer_control</exec_depend>
  <exec_depend>balancer_msgs</exec_depend>
  <exec_depend>balancer_plant</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
