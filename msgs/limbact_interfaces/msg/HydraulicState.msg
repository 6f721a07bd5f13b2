# Internal state of the hydraulic elbow plant, one sample. SI units, named in each field.
std_msgs/Header header
float64 spool_position_m           # m
float64 spool_velocity_m_s         # m/s
float64 valve_flow_a_m3_s          # m³/s into chamber A (negative: out of A)
float64 valve_flow_b_m3_s          # m³/s into chamber B (negative: out of B)
float64 valve_port_pressure_a_pa   # Pa
float64 valve_port_pressure_b_pa   # Pa
float64 chamber_pressure_a_pa      # Pa
float64 chamber_pressure_b_pa      # Pa
float64 supply_pressure_pa         # Pa
float64 actuator_torque_nm         # N·m
float64 spring_torque_nm           # N·m
float64 valve_command_v            # V, the command the plant applied in this step
