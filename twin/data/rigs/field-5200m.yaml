# Seed 000_51bd42a042b0634d, Table 1 and Sect. 3: 5200 m vertical well, PDC bit, top drive.
name: field-5200m
material: {density: 7800, youngs_modulus: 220.0e9, poisson_ratio: 0.29}
top_drive: {inertia: 1000.0}
string:                      # top to bottom
  - {name: drill pipe, od: 0.140, id: 0.119, length: 4733.6}
  - {name: HWDP, od: 0.140, id: 0.076, length: 171.3}
  - {name: drill collars, od: 0.171, id: 0.071, length: 267.1}
  - {name: MWD, od: 0.171, id: 0.071, length: 8.55}
  - {name: LWD, od: 0.171, id: 0.071, length: 19.25}
  - {name: bit, od: 0.216, id: 0.057, length: 0.25}
discretization: {element_length: 100.0}
damping: {modal_ratio: 0.025}
bit: {diameter: 0.216}
