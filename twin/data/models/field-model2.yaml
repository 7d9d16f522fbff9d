# Seed 000_51bd42a042b0634d model number 2: tanh bit-rock curve (Eq. 7) with the seed's
# b = 4.17 klbf.ft, 0.05 /rpm, 0.92 /rpm, 0.05 /rpm^2 in SI (N·m, s/rad, s^2/rad^2).
name: field-model2
top_boundary: setpoint
bit_rock: {law: tanh, params: {b0: 5653.76, b1: 0.477465, b2: 8.78536, b3: 4.55945, wob_ref: 244.2e3}}
effects: []
