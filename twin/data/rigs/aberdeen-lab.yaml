# Seed 003_9ed0fe971ef462ea Chapter 6, University of Aberdeen (CADR) rig: motor -> top
# cable -> hub cylinder -> bottom cable -> BHA with the PDC bit on a sandstone sample.
# Hub and BHA inertias: Table 6.1 (5.382e-3 and 18.9e-3 kg m^2). Cables: Table 6.2,
# k = 5.22 and 2.51 N m/rad; its damping column (4.41, 6.31) follows from d = 2 xi J w_n
# (Eq. 6-5) with J in the 1e-3 units of Table 6.1, hence 4.41e-3 and 6.31e-3 N m s/rad
# (damping ratios about 1.3 %). The motor is a speed source (its inertia is not given;
# 0.1 kg m^2 is a placeholder). The bit size is not given; 1 1/2 in is assumed.
name: aberdeen-lab
lumped:
  inertias: [0.1, 5.382e-3, 18.9e-3]
  stiffness: [5.22, 2.51]
  damping: [4.41e-3, 6.31e-3]
bit: {diameter: 0.0381, depth: 1.0}
