# Stairs: a landing, one flight of 10 steps up, a 3 m landing, one flight of 10 steps down.
# rise = riser height (m), tread = tread depth (m); 2 * 0.17 + 0.29 = 0.63 m (Blondel's rule).
name: stairs
seed: 2
subject: S03
terrain:
  - level: {length: 4.0}
  - stairs_up: {steps: 10, rise: 0.17, tread: 0.29}
  - level: {length: 3.0}
  - stairs_down: {steps: 10, rise: 0.17, tread: 0.29}
  - level: {length: 3.0}
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
