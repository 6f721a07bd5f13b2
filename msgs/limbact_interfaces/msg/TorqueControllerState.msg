# One step of the torque loop (torque_controller/state) with the contribution of each term.
# Every field has one unit, named in it, in every mode; a field the running mode does not have is NaN
# (seha_pi has no pressure loop, the MB modes no volt-valued PI terms). docs/decisions/0011.
std_msgs/Header header
string mode                              # seha_pi, mb, mb_feedforward
float64 torque_reference_nm              # N·m, the reference tracked in this step (mb_feedforward: delayed)
float64 torque_feedback_nm               # N·m, k·(q_act - q_load) (seha_pi) or V_r·(P_A - P_B) (MB modes)
float64 torque_error_nm                  # N·m, reference - feedback
float64 pressure_difference_reference_pa # Pa, MB modes: torque reference / V_r (eq. 17)
float64 pressure_difference_feedback_pa  # Pa, MB modes: P_A - P_B measured
float64 pressure_difference_error_pa     # Pa, MB modes: reference - feedback
float64 p_term_pa_s                      # Pa/s, MB modes: terms of the pressure PI's dP demand (eqs. 17-18)
float64 i_term_pa_s                      # Pa/s
float64 feedforward_pa_s                 # Pa/s
float64 p_term_v                         # V, seha_pi: terms of the PI on the spring torque
float64 i_term_v                         # V
float64 valve_command_v                  # V, the command sent, after saturation
bool saturated                           # true when the output was clamped in this step
float64 saturation_direction             # 1: could not deliver more positive torque this step, -1: more negative, 0: not saturated (decision 0013)
