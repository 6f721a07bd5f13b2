# One controller step with the contribution of each term.
# reference, feedback, error and the terms are in the unit of the controlled quantity
# (N·m for the torque controller, rad for the position controller); output in V.
std_msgs/Header header
string mode          # e.g. pi, pid, seha, mb, idle
float64 reference
float64 feedback
float64 error        # reference - feedback
float64 p_term
float64 i_term
float64 d_term
float64 feedforward
float64 output       # command after saturation, V
bool saturated       # true when the output was clamped in this step
