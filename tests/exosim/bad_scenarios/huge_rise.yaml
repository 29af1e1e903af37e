name: bad
seed: 1
subject: S01
terrain:
  - level: {length: 4.0}
  - stairs_up: {steps: 8, rise: 0.40, tread: 0.29}
