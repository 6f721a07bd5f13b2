# Interaction torque measured by the cuff sensor between the load and the forearm (plant load: arm).
std_msgs/Header header
float64 torque_nm  # torque of the cuff on the arm as measured (noise, quantisation), N·m
