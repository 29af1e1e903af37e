# CI set (exosim regress): a 2 m landing, 4 m down a 6 degree ramp, a 2 m landing
# (LW -> RD -> LW), with a 0.5 s camera blackout and a 0.2 s left-thigh IMU dropout that
# the safety layer must ride through (faults_handled counts them).
name: ci_ramp_down
seed: 4
subject: S05
terrain:
  - level: {length: 2.0}
  - ramp_down: {incline_deg: 6, length: 4.0}
  - level: {length: 2.0}
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
# a person whose swing hip gives way to the exo (exosim.config.PersonConfig), so the
# controller's gains show in how the thigh tracks: the gate sees a gain change
person: {swing_hip_stiffness: 0.05}
faults:
  - {kind: camera_blackout, start_s: 4.0, duration_s: 0.5}
  - {kind: imu_dropout, sensor: left_thigh, start_s: 6.0, duration_s: 0.2}
