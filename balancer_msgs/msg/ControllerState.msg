# What the balance controller computed in one control period (SI units), for logging and plots.

std_msgs/Header header       # stamp: the sim time of the sample the controller used
string controller            # registry name of the controller, e.g. angular_momentum
float64 angular_momentum     # L, angular momentum about the foot of eq (4) (kg m^2/s)
float64 angular_momentum_ref # L_d, the angular momentum it steers towards, eq (24) (kg m^2/s)
float64 com_x                # X, horizontal CoM position relative to the foot, eq (3) (m)
float64 com_x_rate           # time derivative of X (m/s)
float64 q1_target            # balanced q1 of the commanded q2, eq (10) (rad)
float64 q2_target            # commanded hip angle q2d (rad)
float64 q2_target_rate       # its rate q2d' (rad/s), eq (24)
float64 torque               # hip torque the control law asked for (N m)
float64[] gains              # the controller's current gains, in the order of gain_names
string[] gain_names          # names of the gains, e.g. [k_dd, k_d, k_l, k_x] (units per name)
uint64 step                  # index of the plant step this state belongs to
