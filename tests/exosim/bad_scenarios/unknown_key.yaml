name: bad
seed: 1
subject: S01
terrain:
  - level: {length: 4.0}
colour: red
