# Truth model of the puc-lab scenario (seed 003_9ed0fe971ef462ea).
# Brake friction: the Stribeck fit of Table 4.1 at N = 50 N, T_C = 0.1167 N m,
# T_S = 0.4146 N m, V_S = 0.1138 rad/s (Eq. 4-3/4-4), as exp_decay with
# mu = T / (N a), a = 0.091 m: mu_static = 0.0911, mu_kinetic = 0.0256, gamma = 1/V_S.
# Motor: PI voltage loop of Eq. 4-12 (kappa_p = 2.8, kappa_i = 3.5, Table 2.2) seen as a
# torque loop on the motor inertia (Eq. 4-11 with L neglected, eta = 8, K_T = 0.126 N m/A,
# K_E = 0.0602 V s/rad, R = 0.33 ohm): tau = (eta K_T / R) (kappa_p e + kappa_i int e)
# - (eta^2 K_T K_E / R) w. For a constant reference the back-EMF term adds to the
# proportional gain (its constant part goes into the integral state):
# kp = (8 * 0.126 * 2.8 + 64 * 0.126 * 0.0602) / 0.33 = 10.02 N m s/rad,
# ki = 8 * 0.126 * 3.5 / 0.33 = 10.69 N m/rad. The motor's internal friction T_f is a
# constant load the integral takes up.
name: puc-lab-model
top_boundary: setpoint
bit_rock:
  law: exp_decay
  params: {mu_static: 0.0911, mu_kinetic: 0.0256, gamma: 8.787}
effects:
  - {name: topdrive_control, params: {kp: 10.02, ki: 10.69}}
