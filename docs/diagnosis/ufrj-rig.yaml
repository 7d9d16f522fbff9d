# UFRJ drill-string test rig (Real et al. 2018, shared/data/ufrj): no geometry is known, so
# it is a lumped chain, motor (top) and bit disc joined by the shaft. The motor speed is
# measured and imposed (top_boundary measured_speed), so the motor inertia only enters the
# motor torque. Bit inertia, shaft stiffness and damping are first guesses for
# `twin calibrate`, the best of a coarse grid (k 1-20 N m/rad, J 0.002-0.01 kg m^2,
# c 0.002-0.05 N m s/rad) on 5-15 s of the log; the bit radius is the R_b = 0.091 m of the
# real_hysteresis law.
name: ufrj-lab
lumped:
  inertias: [0.1, 0.002]
  stiffness: [5.0]
  damping: [0.05]
bit: {diameter: 0.182}
