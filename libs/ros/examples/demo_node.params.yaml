/**:
  ros__parameters:
    frame_id: elbow_link  # frame of published messages
    gain_v_per_nm: 0.05  # proportional gain of the demo loop [V/(N·m)] (0.0 ≤ value ≤ 10.0 V/(N·m)) (live)
    limits:
      u_max_v: 10.0  # highest valve command [V] (-10.0 ≤ value ≤ 10.0 V) (live)
      u_min_v: -10.0  # lowest valve command [V] (-10.0 ≤ value ≤ 10.0 V) (live)
    mode: pi  # control law (one of: pi, pid, idle) (live)
    rate_hz: 50  # publishing rate [Hz] (1 ≤ value ≤ 1000 Hz)
    valve:
      underlap_m: [5e-6, 5e-6, 5e-6, 5e-6]  # valve underlap per edge [m] (0.0 ≤ value ≤ 0.001 m; 4 elements)

