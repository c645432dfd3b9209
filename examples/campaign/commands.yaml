# Wheel commands of the example campaign (config/microsat.yaml): a 10 s slew about body
# z with rw_a and rw_c (motor torques [N m]), then hold. The campaign disperses their
# scale and times.
- {t: 1.0, wheels: {rw_a: 0.001, rw_c: -0.001}}
- {t: 11.0, wheels: {rw_a: -0.001, rw_c: 0.001}}
- {t: 21.0, wheels: {rw_a: 0.0, rw_c: 0.0}}
