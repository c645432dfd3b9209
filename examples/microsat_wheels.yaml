# Wheel commands for config/microsat.yaml (propagate --commands): motor torques [N m].
# A 30 s spin-up of rw_a and rw_b in opposite senses (the body turns about -x + y), then
# rw_a runs into its speed limit (628.3 rad/s) while rw_b is braked back to rest.
- {t: 1.0, wheels: {rw_a: 0.001, rw_b: -0.001}}
- {t: 31.0, wheels: {rw_b: 0.001}}
- {t: 61.0, wheels: {rw_a: 0.0, rw_b: 0.0}}
