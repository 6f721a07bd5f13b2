# Joint torque set-point.
std_msgs/Header header
float64 torque_nm  # N·m
float64 torque_rate_nm_s  # N·m/s, time derivative of the set-point (0 when unknown)
