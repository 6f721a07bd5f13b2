# The diagnostic controller's command for one period: transparent (tracking false, position fields
# NaN) or position tracking of the reference point with the point tau_lead ahead for the feed-forward.
std_msgs/Header header
bool tracking
float64 position_rad
float64 velocity_rad_s
float64 acceleration_rad_s2
float64 ahead_position_rad
float64 ahead_velocity_rad_s
float64 ahead_acceleration_rad_s2
