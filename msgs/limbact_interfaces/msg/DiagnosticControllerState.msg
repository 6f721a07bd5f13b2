# One period of the diagnostic controller (outer law and torque loop).
std_msgs/Header header
string family                         # seha, mb or mbff
bool tracking                         # false: transparent; true: position tracking
float64 torque_reference_nm           # T_r handed to the torque loop, N·m
float64 compensation_nm               # inertia and friction feed-forward in T_r, N·m
float64 interaction_term_nm           # interaction-torque term of T_r, N·m
float64 feedback_nm                   # PID on the tracking error, N·m
float64 velocity_estimate_rad_s       # filtered load velocity, rad/s
float64 acceleration_estimate_rad_s2  # its filtered difference, rad/s²
float64 valve_command_v               # valve command of the period, V
