"""The ROS 2 layer of balancer_plant: the plant and link nodes and the plumbing every node shares
(QoS, /diagnostics, parameters, message conversions, spinning). Everything that imports rclpy
lives in a ``ros`` subpackage; the rest of the package is pure Python."""
