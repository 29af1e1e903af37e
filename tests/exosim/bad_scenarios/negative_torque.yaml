name: bad
seed: 1
subject: S01
terrain:
  - level: {length: 4.0}
exo: {peak_torque_nm: -5}
