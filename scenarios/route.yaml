# A building route like the paper's: every terrain (LW, SA, SD, RA, RD) twice, and every
# transition between level and the others (LW<->SA, LW<->SD, LW<->RA, LW<->RD), including
# ramp<->stairs changes across short 1.2 m landings (RD->SD, RA->SA, SA->RD, SD->RA).
# Flights have 8-10 steps and ramps are 6-8 m, so each terrain gives several strides.
# About 63 m long: roughly 70 s of walking.
name: route
seed: 7
subject: S01
terrain:
  - level: {length: 5.0}
  - stairs_up: {steps: 10, rise: 0.16, tread: 0.29}     # LW -> SA
  - level: {length: 3.0}                                # SA -> LW
  - ramp_down: {incline_deg: 8, length: 7.0}            # LW -> RD
  - level: {length: 1.2}                                # RD -> LW (short landing)
  - stairs_down: {steps: 8, rise: 0.16, tread: 0.29}    # LW -> SD
  - level: {length: 4.0}                                # SD -> LW
  - ramp_up: {incline_deg: 6, length: 8.0}              # LW -> RA
  - level: {length: 1.2}                                # RA -> LW (short landing)
  - stairs_up: {steps: 9, rise: 0.17, tread: 0.28}      # LW -> SA
  - level: {length: 1.2}                                # SA -> LW (short landing)
  - ramp_down: {incline_deg: 10, length: 6.0}           # LW -> RD
  - level: {length: 3.0}                                # RD -> LW
  - stairs_down: {steps: 10, rise: 0.165, tread: 0.29}  # LW -> SD
  - level: {length: 1.2}                                # SD -> LW (short landing)
  - ramp_up: {incline_deg: 7, length: 7.0}              # LW -> RA
  - level: {length: 4.0}                                # RA -> LW
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
