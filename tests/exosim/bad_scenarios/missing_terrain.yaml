name: bad
seed: 1
subject: S01
