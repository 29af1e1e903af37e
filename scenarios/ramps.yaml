# Ramps: a landing, 8 m up at 8 degrees, a 3 m landing, 8 m down at 8 degrees.
# Ramp length is horizontal (m); each ramp rises or falls 8 m * tan(8 deg) = 1.12 m.
name: ramps
seed: 3
subject: S02
terrain:
  - level: {length: 4.0}
  - ramp_up: {incline_deg: 8, length: 8.0}
  - level: {length: 3.0}
  - ramp_down: {incline_deg: 8, length: 8.0}
  - level: {length: 3.0}
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
