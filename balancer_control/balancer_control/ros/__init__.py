"""The ROS 2 layer of balancer_control: the sensor and controller nodes and the reference
messages. Everything that imports rclpy lives in a ``ros`` subpackage; the rest is pure Python."""
