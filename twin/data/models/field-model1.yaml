# Seed 000 model number 1: the field-identified piecewise bit-rock curve (Eq. 5).
name: field-model1
top_boundary: setpoint
bit_rock: {law: field_piecewise, params: {wob_ref: 244.2e3}}
effects: []
