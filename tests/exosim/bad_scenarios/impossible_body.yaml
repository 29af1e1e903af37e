name: bad
seed: 1
subject: {height: 1.50, mass: 140, sex: male}
terrain:
  - level: {length: 4.0}
