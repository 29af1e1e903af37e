name: bad
seed: 1
subject: S01
terrain:
  - ramp_up: {incline_deg: 10, length: 4.0}
  - stairs_down: {steps: 8, rise: 0.16, tread: 0.29}
