"""The ROS 2 layer of balancer_bringup_scripts: the reference node, the recorder, the bringup and
balancer-cmd. Everything that imports rclpy lives in a ``ros`` subpackage; the rest is pure."""
