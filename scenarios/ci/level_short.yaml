# CI set (exosim regress): 6 m of level floor, about 7 strides a leg, 8 s of walking.
# Short on purpose: the whole CI set must run in a couple of minutes on 2 cores.
name: ci_level
seed: 1
subject: S01
terrain:
  - level: {length: 6.0}
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
# a person whose swing hip gives way to the exo (exosim.config.PersonConfig), so the
# controller's gains show in how the thigh tracks: the gate sees a gain change
person: {swing_hip_stiffness: 0.05}
