name: bad
seed: 1
subject: S01
terrain:
  - level: {length: 4.0}
  - ramp_up: {incline_deg: 35, length: 5.0}
