name: bad
seed: 1
subject: S01
terrain:
  - level: {length: 4.0}
  - stairs_up: {steps: 8.5, rise: 0.16, tread: 0.29}
