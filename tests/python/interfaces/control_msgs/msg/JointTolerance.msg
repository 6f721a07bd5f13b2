# Bounds on a joint's error: 0 = the controller's default, -1 = not checked, > 0 the bound.
string name
float64 position  # rad or m
float64 velocity  # rad/s or m/s
float64 acceleration  # rad/s^2 or m/s^2
