# Truth model of the snl-lab scenario: Huang et al. (2018) cutting + contact friction with
# seed 002_09bf9b4a8236ce8f's SNL fit for the rigid 4-blade bit at 5000 lb (Table 3.15,
# Eq. 71-74: eps = 2e8 Pa, 4 blades, d = 7.11e-5 m, mu_sb = 0.001, mu_cb = 0.07,
# gamma_b = 0.04); the top drive holds the set speed (Eq. 54).
name: snl-lab-model
top_boundary: setpoint
bit_rock:
  law: huang
  params: {mu_static: 0.001, mu_kinetic: 0.07, gamma: 0.04, specific_energy_pa: 2.0e8, blades: 4, depth_of_cut_m: 7.11e-5}
effects: []
