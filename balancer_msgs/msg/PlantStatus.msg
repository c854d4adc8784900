# The simulated plant's status after one step: time, actuator electrics and whether it fell.

std_msgs/Header header  # stamp: sim time
float64 sim_time        # simulated time (s), the same instant as header.stamp
uint64 step             # index of the plant step
float64 motor_voltage   # motor terminal voltage (V); 0 without a motor model
float64 motor_current   # motor current (A); 0 without a motor model
bool servo_saturated    # true while the servo voltage is at its limit
bool fallen             # true once the robot has fallen (the run is over)
string fall_reason      # why it fell, empty while it has not
