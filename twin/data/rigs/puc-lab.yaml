# Seed 003_9ed0fe971ef462ea, PUC-Rio test rig (Chapter 2, Sect. 4.3-4.4): DC motor with an
# 8:1 gearbox driving disc D2 through a 1.7 m, 3 mm shaft.
# Inertias: J_m = 0.0234 kg m^2 (motor, from its manual) and J_d = 0.0149 kg m^2 (disc,
# measured) (Sect. 4.4). Shaft and dampings: the Stribeck column of Table 4.1, identified
# together with the brake friction of the truth model: k = 0.1593 N m/rad,
# c = 0.0012 N m s/rad, c_d = 0.0033 N m s/rad (disc), c_m = 0.0175 N m s/rad (motor)
# (Table 5.1's experimental k = 0.3482, d = 0.0022 is the static identification).
# The motor's back-EMF is part of its speed loop (see puc-lab-model.yaml).
# The brake pin acts at distance a from the disc centre (Eq. 4-10); a is not given, the
# disc radius 91 mm is used, so the "bit" diameter is 0.182 m.
name: puc-lab
lumped:
  inertias: [0.0234, 0.0149]
  stiffness: [0.1593]
  damping: [0.0012]
  ground_damping: [0.0175, 0.0033]
bit: {diameter: 0.182}
