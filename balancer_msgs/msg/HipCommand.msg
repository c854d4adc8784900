# The hip actuator command the controller sends to the plant for one control period.

uint8 MODE_TORQUE=0    # value is a hip torque (N m)
uint8 MODE_VELOCITY=1  # value is a hip joint velocity (rad/s)

std_msgs/Header header  # stamp: the sim time of the sample the command was computed from
uint8 mode              # MODE_TORQUE or MODE_VELOCITY
float64 value           # the command: N m for MODE_TORQUE, rad/s for MODE_VELOCITY
uint64 step             # index of the plant step this command answers (lockstep handshake)
float64 q2_reference    # the hip angle q2d the controller steers to at this step (rad), for
                        # the plant's status (the true robot's balanced q1 of it); 0 if unset
