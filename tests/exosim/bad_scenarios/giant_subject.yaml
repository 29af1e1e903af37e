name: bad
seed: 1
subject: {height: 2.60, mass: 90, sex: male}
terrain:
  - level: {length: 4.0}
