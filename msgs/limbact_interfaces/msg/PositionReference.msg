# Joint position set-point with its first two derivatives.
std_msgs/Header header
float64 position_rad         # rad
float64 velocity_rad_s       # rad/s
float64 acceleration_rad_s2  # rad/s²
