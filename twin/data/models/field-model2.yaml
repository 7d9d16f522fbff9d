# Seed 000 model number 2: tanh bit-rock curve (Eq. 7), b = 4.17, 0.05, 0.92, 0.05.
name: field-model2
top_boundary: setpoint
bit_rock: {law: tanh, params: {b0: 4.17, b1: 0.05, b2: 0.92, b3: 0.05, wob_ref: 244.2e3}}
effects: []
