# The PUC-Rio rig of seed 003_9ed0fe971ef462ea (Sect. 4.3-4.4) as the wave equation sees it:
# the motor and gearbox (J_m = 0.0234 kg m^2, bearing damping c_m = 0.0175 N m s/rad) drive
# the disc (J_d = 0.0149 kg m^2, c_d = 0.0033 N m s/rad) through a 1.7 m, 3 mm steel shaft.
# The seed identifies the shaft's stiffness as k = 0.1593 N m/rad (Table 4.1, Stribeck
# column), less than steel gives (Table 5.1 measures 0.3482 statically), so the modulus
# here is the effective one: G = k L / J = 3.406e10 Pa, E = 2 G (1 + nu). Its damping
# c = 0.0012 N m s/rad is Kelvin-Voigt eta = c / k, which puts 1.57 % on the first mode
# (omega_1 = sqrt(k (1/J_m + 1/J_d)) = 4.18 rad/s). The brake pin acts at 91 mm.
name: puc-lab-shaft
material: {density: 7800, youngs_modulus: 8.7864e10, poisson_ratio: 0.29}
top_drive: {inertia: 0.0234, damping: 0.0175}
string:
  - {name: shaft, od: 0.003, id: 0.0, length: 1.7}
discretization: {element_length: 0.425}
damping: {modal_ratio: 0.01572}
bit: {diameter: 0.182, inertia: 0.0149, damping: 0.0033}
