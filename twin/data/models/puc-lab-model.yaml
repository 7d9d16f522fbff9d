# Truth model of the puc-lab scenario (seed 003_9ed0fe971ef462ea).
# Brake friction: the Stribeck fit of Table 4.1 at N = 50 N, T_C = 0.1167 N m,
# T_S = 0.4146 N m, V_S = 0.1138 rad/s (Eq. 4-3/4-4), as exp_decay with
# mu = T / (N a), a = 0.091 m: mu_static = 0.0911, mu_kinetic = 0.0256, gamma = 1/V_S.
# Motor: PI voltage loop of Eq. 4-12 (kappa_p = 2.8, kappa_i = 3.5, Table 2.2) as a torque
# loop on the motor inertia, gains eta K_T kappa / R (eta = 8, K_T = 0.126 N m/A,
# R = 0.33 ohm): kp = 8.553 N m s/rad, ki = 10.69 N m/rad.
name: puc-lab-model
top_boundary: setpoint
bit_rock:
  law: exp_decay
  params: {mu_static: 0.0911, mu_kinetic: 0.0256, gamma: 8.787}
effects:
  - {name: topdrive_control, params: {kp: 8.553, ki: 10.69}}
