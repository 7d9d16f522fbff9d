# Reversible tanh bit-rock law (seed 002_09bf9b4a8236ce8f Eq. 43, seed 000 Eq. 7) driven by
# the measured motor speed; b0 at the log's mean WOB (550 N). First guesses from the binned
# TOB-bit speed curve of the log, for `twin calibrate`.
name: ufrj-tanh
top_boundary: measured_speed
bit_rock:
  law: tanh
  params: {b0: 1.5, b1: 20.0, b2: 1.0, b3: 0.5, wob_ref: 550.0}
effects: []
