# The commanded hip angle: the controller balances the robot at (or moves it to) this q2.

std_msgs/Header header  # stamp: the time the setpoint takes effect
float64 q2              # commanded hip angle q2d (rad), link 2 relative to link 1; straight = 0
