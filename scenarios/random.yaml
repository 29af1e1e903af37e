# A random building route of 12 segments (level landings alternating with flights and ramps),
# drawn from the seed within building ranges: rise 0.15-0.19 m, tread 0.25-0.32 m, flights of
# 3-12 steps, ramps 4-15 deg, landings 1.2-6 m. Same seed, same route; change the seed for
# another one. See it with:  exosim scenario show scenarios/random.yaml
name: random
seed: 7
subject: S05
terrain: {random: {segments: 12}}
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
