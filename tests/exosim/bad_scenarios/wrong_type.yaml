name: bad
seed: seven
subject: S01
terrain:
  - level: {length: 4.0}
