name: bad
seed: 1
subject: S01
seed: 2
terrain:
  - level: {length: 4.0}
