# Internal state of the hydraulic elbow plant, one sample. SI units, named in each field; pressures gauge.
std_msgs/Header header
float64 spool_position_m           # m
float64 spool_velocity_m_s         # m/s
# Flows at the valve's ports, positive from the valve into the hose towards the chamber. They reach
# the chambers one hose delay L/c later (about 8 ms on the reference plant), smoothed by the hose:
# they are not the chambers' flows.
float64 valve_port_flow_a_m3_s     # m³/s into hose A (negative: from hose A back into the valve); Q_A of eq. 1
float64 valve_port_flow_b_m3_s     # m³/s into hose B (negative: from hose B back into the valve); -Q_B of eq. 2
float64 valve_port_pressure_a_pa   # Pa
float64 valve_port_pressure_b_pa   # Pa
float64 chamber_pressure_a_pa      # Pa
float64 chamber_pressure_b_pa      # Pa
float64 supply_pressure_pa         # Pa
float64 actuator_torque_nm         # N·m
float64 spring_torque_nm           # N·m
float64 valve_command_v            # V, the command the plant applied in this step
float64 min_pressure_pa            # Pa, lowest pressure anywhere in the circuit (hose nodes, chambers)
bool cavitation                    # min_pressure_pa below tank pressure: the model's pressures are not physical here
