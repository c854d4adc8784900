<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>balancer_control</name>
  <version>0.1.0</version>
  <description>Balance controllers of the 2D balancer: the angular-momentum controller (eq 12) and its 2012 predecessor, comparison controllers, velocity observer.</description>
  <maintainer email="maintainers@balancer.invalid">2D balancer maintainers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>balancer_msgs</exec_depend>
  <exec_depend>balancer_plant</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
