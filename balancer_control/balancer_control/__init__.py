"""Balance controllers of the 2D balancer and their gain design (no ROS)."""
