# Servo-valve command.
std_msgs/Header header
float64 u_v  # valve command, V
