# The simulated forearm's true signals (for recording; a real rig has none of these).
std_msgs/Header header
float64 position_rad                # true joint angle of the arm (= q_load), rad
float64 equilibrium_rad             # q_eq driven by the voluntary movement, rad
float64 equilibrium_velocity_rad_s  # rad/s
float64 intrinsic_torque_nm         # -K(q - q_eq) - B(qd - qd_eq), N·m
float64 reflex_torque_nm            # delayed stretch reflex, N·m
float64 interaction_torque_nm       # true interaction torque before the sensor, N·m
