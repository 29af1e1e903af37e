# CI set (exosim regress): a 2 m landing, 4 m up a 6 degree ramp, a 2 m landing
# (LW -> RA -> LW transitions), about 9 s of walking.
name: ci_ramp_up
seed: 3
subject: S02
terrain:
  - level: {length: 2.0}
  - ramp_up: {incline_deg: 6, length: 4.0}
  - level: {length: 2.0}
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
# a person whose swing hip gives way to the exo (exosim.config.PersonConfig), so the
# controller's gains show in how the thigh tracks: the gate sees a gain change
person: {swing_hip_stiffness: 0.05}
