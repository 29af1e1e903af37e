# Level walking: 20 m of flat floor (about 14 strides), the simplest scenario.
# The person starts standing 1 m before the first segment (x = -1 m) and walks along +x.
# Check it with:  exosim scenario check scenarios/level.yaml
name: level
seed: 1
subject: S01                 # a built-in subject (S01..S10), or {height: 1.80, mass: 75, sex: male}
terrain:
  - level: {length: 20.0}    # metres
exo: {peak_torque_nm: 20}    # the default hip exoskeleton; "none" to walk without it
sensors: {noise: default, rgb: false}
