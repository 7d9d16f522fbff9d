# Seed 002_09bf9b4a8236ce8f, Sandia Hard Rock Drilling Facility, rigid configuration.
# Torsional EOM of Table 3.12 (Eq. 54-57): J_T = 0.0536 kg m^2, c_T = 209.82 N m s/rad,
# k_T = 58962 N m/rad between the top drive and the drill collar with the bit.
# Drill collar OD 3 in, ID 2.27 in, L_dc = 10 ft (Eq. 50); 3 3/4 in PDC bit (Tables 3.1/3.2;
# the seed calls 0.09525 m the bit radius, which is the 3 3/4 in diameter).
# The top drive is a speed source in the seed (phi_rt' t in Eq. 54): its inertia is not given
# and only enters the motor torque; 1 kg m^2 is a placeholder.
name: snl-lab
lumped:
  inertias: [1.0, 0.0536]
  stiffness: [58962.0]
  damping: [209.82]
bit: {diameter: 0.09525, depth: 3.048}
