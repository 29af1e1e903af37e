<!-- Visual materials shared by the exosim person and exoskeleton (no physics here). -->
<mujoco model="materials">
  <asset>
    <material name="skin" rgba="0.80 0.64 0.52 1"/>
    <material name="cloth" rgba="0.25 0.35 0.55 1"/>
    <material name="shoe" rgba="0.15 0.15 0.15 1"/>
    <material name="contact" rgba="0.9 0.2 0.2 0.6"/>
    <material name="exo_frame" rgba="0.85 0.85 0.88 1"/>
    <material name="exo_motor" rgba="0.10 0.10 0.12 1"/>
    <material name="exo_strap" rgba="0.05 0.35 0.30 1"/>
  </asset>
</mujoco>
