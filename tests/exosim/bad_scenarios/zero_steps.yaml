name: bad
seed: 1
subject: S01
terrain:
  - level: {length: 4.0}
  - stairs_down: {steps: 0, rise: 0.16, tread: 0.29}
