# The simulated plant's status after one step: time, actuator electrics, whether it fell, and the
# real-time command counts and watchdog.

std_msgs/Header header  # stamp: sim time
float64 sim_time        # simulated time (s), the same instant as header.stamp
uint64 step             # index of the plant step
float64 motor_voltage   # motor terminal voltage (V); 0 without a motor model
float64 motor_current   # motor current (A); 0 without a motor model
bool servo_saturated    # true while the servo voltage is at its limit
bool fallen             # true once the robot has fallen (the run is over)
string fall_reason      # why it fell, empty while it has not
float64 hip_torque      # mean hip torque applied over the step [t_k, t_k+1) (N m)
float64 q1_reference    # balanced q1 of the hip reference for the TRUE robot, eq (10) (rad)
uint64 late_commands    # real-time mode: commands that arrived after their step was integrated
uint64 missing_commands # real-time mode: steps no command answered at all (lost, never sent)
string fault            # why the plant stopped without the robot falling (a missing input), or ''
bool safe_state         # real-time mode: the command watchdog has put the actuator in its safe state
                        # (latched until the plant restarts): zero hip torque, or servo off (0 V)
string safe_state_reason  # why (which command was the last fresh one, and when), or ''
float64[] command_latencies  # for every /hip_command received since the previous status: the
                             # wall time (s) from publishing the /joint_states it answers to its
                             # arrival (lockstep: one, this step's; real time: 0, 1 or more)
uint32[] late_histogram  # real-time mode, since the start: index i counts the commands that
                         # arrived i periods late (0: before their step was integrated)
