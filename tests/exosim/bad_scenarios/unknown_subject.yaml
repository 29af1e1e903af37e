name: bad
seed: 1
subject: S11
terrain:
  - level: {length: 4.0}
