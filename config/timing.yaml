# Rates shared by every node of the graph (the `/**` wildcard applies to all nodes).
# Lockstep: the plant owns sim time; it integrates one attitude-loop period per tick and only
# when the rotor command of that tick has arrived. Each rate must divide the one above it.
/**:
  ros__parameters:
    physics_rate_hz: 1000.0   # RK4 step of the plant
    attitude_rate_hz: 250.0   # attitude + body-rate loop: the lockstep tick (4 physics steps)
    position_rate_hz: 50.0    # position + velocity loop, fuzzy scheduler and RBF compensator
