<!--
  exosim humanoid TEMPLATE: topology, names, classes and contact/joint defaults only.
  Every dimension, mass, inertia, joint axis and range below is a placeholder:
  exosim.humanoid.build_humanoid(subject) overwrites all of them from de Leva's fractions
  and exosim/conventions.py (the only source of names, axes and signs). Body frames are
  world-aligned at qpos0 (x forward, y left, z up); joints sit at their body's origin.
  Collision: only the foot contact spheres collide (contype 2, conaffinity 1), and only with
  geoms of contype 1 (the terrain); every other human geom is visual (contype/conaffinity 0).
-->
<mujoco model="subject">
  <include file="materials.xml"/>
  <compiler angle="radian"/>
  <default>
    <default class="human">
      <joint type="hinge" limited="true" damping="0.5" armature="0.02" range="-1 1"/>
      <geom type="capsule" contype="0" conaffinity="0" group="2" material="skin"/>
      <site group="4" size="0.01"/>
      <default class="human_contact">
        <geom type="sphere" size="0.02" contype="2" conaffinity="1" priority="1" condim="3"
              friction="1.0 0.005 0.0001" solref="0.008 1" solimp="0.95 0.99 0.001 0.5 2"
              material="contact"/>
      </default>
      <default class="human_sensor">
        <site type="box" size="0.02 0.015 0.006" rgba="0.1 0.6 0.9 1"/>
      </default>
      <default class="human_cuff">
        <site type="sphere" size="0.012" rgba="0.9 0.6 0.1 1"/>
      </default>
      <default class="human_marker">
        <site type="sphere" size="0.008" rgba="1 0 0 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="pelvis" pos="0 0 0.93" childclass="human">
      <freejoint name="root"/>
      <inertial pos="0 0 0.03" mass="1" diaginertia="0.01 0.01 0.01"/>
      <geom name="pelvis_geom" type="box" size="0.09 0.14 0.08" material="cloth"/>
      <site name="imu_back" class="human_sensor"/>
      <body name="torso">
        <inertial pos="0 0 0.2" mass="1" diaginertia="0.01 0.01 0.01"/>
        <joint name="lumbar_flex"/>
        <joint name="lumbar_bend"/>
        <joint name="lumbar_rot"/>
        <geom name="torso_geom" type="box" size="0.1 0.15 0.2"/>
        <camera name="chest_depth" fovy="58"/>
        <body name="head">
          <inertial pos="0 0 0.15" mass="1" diaginertia="0.01 0.01 0.01"/>
          <geom name="neck_geom" fromto="0 0 0 0 0 0.1" size="0.05"/>
          <geom name="head_geom" type="sphere" pos="0 0 0.2" size="0.1"/>
        </body>
        <body name="upper_arm_l">
          <inertial pos="0 0 -0.15" mass="1" diaginertia="0.01 0.01 0.01"/>
          <joint name="shoulder_flex_l"/>
          <joint name="shoulder_abd_l"/>
          <geom name="upper_arm_l_geom" fromto="0 0 0 0 0 -0.3" size="0.04" material="cloth"/>
          <body name="forearm_l">
            <inertial pos="0 0 -0.15" mass="1" diaginertia="0.01 0.01 0.01"/>
            <joint name="elbow_l"/>
            <geom name="forearm_l_geom" fromto="0 0 0 0 0 -0.26" size="0.035"/>
            <geom name="hand_l_geom" type="sphere" pos="0 0 -0.33" size="0.045"/>
          </body>
        </body>
        <body name="upper_arm_r">
          <inertial pos="0 0 -0.15" mass="1" diaginertia="0.01 0.01 0.01"/>
          <joint name="shoulder_flex_r"/>
          <joint name="shoulder_abd_r"/>
          <geom name="upper_arm_r_geom" fromto="0 0 0 0 0 -0.3" size="0.04" material="cloth"/>
          <body name="forearm_r">
            <inertial pos="0 0 -0.15" mass="1" diaginertia="0.01 0.01 0.01"/>
            <joint name="elbow_r"/>
            <geom name="forearm_r_geom" fromto="0 0 0 0 0 -0.26" size="0.035"/>
            <geom name="hand_r_geom" type="sphere" pos="0 0 -0.33" size="0.045"/>
          </body>
        </body>
      </body>
      <body name="thigh_l" childclass="human">
        <inertial pos="0 0 -0.2" mass="1" diaginertia="0.01 0.01 0.01"/>
        <joint name="hip_flex_l"/>
        <joint name="hip_add_l"/>
        <joint name="hip_rot_l"/>
        <geom name="thigh_l_geom" fromto="0 0 0 0 0 -0.4" size="0.07" material="cloth"/>
        <site name="imu_thigh_l" class="human_sensor"/>
        <site name="thigh_cuff_l" class="human_cuff"/>
        <body name="shank_l">
          <inertial pos="0 0 -0.2" mass="1" diaginertia="0.01 0.01 0.01"/>
          <joint name="knee_l"/>
          <geom name="shank_l_geom" fromto="0 0 0 0 0 -0.4" size="0.045"/>
          <body name="foot_l">
            <inertial pos="0.05 0 -0.03" mass="1" diaginertia="0.01 0.01 0.01"/>
            <joint name="ankle_flex_l"/>
            <joint name="ankle_inv_l"/>
            <geom name="foot_l_geom" type="box" size="0.13 0.045 0.03" material="shoe"/>
            <geom name="heel_med_l" class="human_contact"/>
            <geom name="heel_lat_l" class="human_contact"/>
            <geom name="toe_med_l" class="human_contact"/>
            <geom name="toe_lat_l" class="human_contact"/>
            <geom name="ball_med_l" class="human_contact"/>
            <geom name="ball_lat_l" class="human_contact"/>
            <site name="heel_l" class="human_marker"/>
            <site name="toe_l" class="human_marker"/>
          </body>
        </body>
      </body>
      <body name="thigh_r" childclass="human">
        <inertial pos="0 0 -0.2" mass="1" diaginertia="0.01 0.01 0.01"/>
        <joint name="hip_flex_r"/>
        <joint name="hip_add_r"/>
        <joint name="hip_rot_r"/>
        <geom name="thigh_r_geom" fromto="0 0 0 0 0 -0.4" size="0.07" material="cloth"/>
        <site name="imu_thigh_r" class="human_sensor"/>
        <site name="thigh_cuff_r" class="human_cuff"/>
        <body name="shank_r">
          <inertial pos="0 0 -0.2" mass="1" diaginertia="0.01 0.01 0.01"/>
          <joint name="knee_r"/>
          <geom name="shank_r_geom" fromto="0 0 0 0 0 -0.4" size="0.045"/>
          <body name="foot_r">
            <inertial pos="0.05 0 -0.03" mass="1" diaginertia="0.01 0.01 0.01"/>
            <joint name="ankle_flex_r"/>
            <joint name="ankle_inv_r"/>
            <geom name="foot_r_geom" type="box" size="0.13 0.045 0.03" material="shoe"/>
            <geom name="heel_med_r" class="human_contact"/>
            <geom name="heel_lat_r" class="human_contact"/>
            <geom name="toe_med_r" class="human_contact"/>
            <geom name="toe_lat_r" class="human_contact"/>
            <geom name="ball_med_r" class="human_contact"/>
            <geom name="ball_lat_r" class="human_contact"/>
            <site name="heel_r" class="human_marker"/>
            <site name="toe_r" class="human_marker"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
