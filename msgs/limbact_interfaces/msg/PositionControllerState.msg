# One step of the position loop (position_controller/state) with the contribution of each term.
# Every field has one unit, named in it, in every mode; a field the running mode does not have is NaN
# (the cascade modes send a torque reference, seha_pi a valve command). docs/decisions/0011.
std_msgs/Header header
string mode                     # seha_pi, seha_cascade, mb_cascade, mb_trajectory
float64 position_reference_rad  # rad, the reference tracked in this step (mb_trajectory: the trajectory point)
float64 position_feedback_rad   # rad, measured q_load
float64 position_error_rad      # rad, reference - feedback
float64 p_term_nm               # N·m, cascade modes: PID terms and inverse-model feed-forward
float64 i_term_nm               # N·m
float64 d_term_nm               # N·m
float64 feedforward_nm          # N·m
float64 torque_reference_nm     # N·m, cascade modes: the torque reference sent, after saturation
float64 p_term_v                # V, seha_pi: PID terms
float64 i_term_v                # V
float64 d_term_v                # V
float64 valve_command_v         # V, seha_pi: the valve command sent, after saturation
bool saturated                  # true when the output was clamped in this step
