# The paper's MB position loop as it ran before issue 23 (Fig. 7: PI + D on the measurement, tuned once on the
# 200 mrad step, no friction compensation). Pass it after position_controller.yaml to run the paper's MB row as it
# was, e.g. `limbact-sim experiment --id all --params params/position_controller.yaml
# --params params/position_controller_paper_mb.yaml --out DIR`; see docs/tuning.md.
/**/position_controller:
  ros__parameters:
    mb_cascade:
      p: 200.0               # N·m/rad
      i: 500.0               # N·m/(rad·s)
      d: 10.0                # N·m·s/rad
    mb_cascade_friction:
      torque_nm: 0.0         # off
