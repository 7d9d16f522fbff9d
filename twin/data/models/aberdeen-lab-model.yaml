# Truth model of the aberdeen-lab scenario (seed 003_9ed0fe971ef462ea Chapter 6).
# The seed identifies no friction parameters; these are chosen so the top-speed sweep
# (WOB 220 N) shows what Fig. 6.7/6.8 show: stick-slip at 13.5 and 27 rpm with the bit
# reaching about three times the top speed, none at 54 rpm.
# Bit-rock: exp_decay (Navarro-López form) with a viscous term c_b. Hub-wall contact
# (Sect. 6.3.2): borehole_friction on the hub node only (depth 0.3-0.7 m of the 1 m
# lumped string), normal force 20 N at a 50 mm contact radius.
name: aberdeen-lab-model
top_boundary: setpoint
bit_rock:
  law: exp_decay
  params: {mu_static: 0.5, mu_kinetic: 0.35, gamma: 2.0, c_b: 0.02}
effects:
  - name: borehole_friction
    params: {mu: 0.3, side_force_n_per_m: 50.0, depth_top_m: 0.3, depth_bottom_m: 0.7, r_contact_m: 0.05, w_reg: 0.5}
