<!--
  Unitree G1, legs only (12 DoF), for dribble: the second robot, loaded by the same code as the
  T1 from this file plus robot.toml. Kinematics (joint order, offsets, axes, limits, efforts) from
  ../shared/reference/robot-facts.md §5 (unitree_rl_gym g1_12dof.urdf). The facts give only the
  total mass (32.11 kg), so the link masses, inertias and collision shapes below are OUR
  ASSUMPTIONS (pelvis + torso 17.0 kg; per leg 1.35/1.52/1.70/1.93/0.07/0.98 kg), not Unitree's.
-->
<mujoco model="g1_legs_dribble">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <default>
    <joint damping="0" frictionloss="0" limited="true"/>
    <geom contype="1" conaffinity="1" friction="1.0 0.005 0.0001" condim="3"/>
  </default>
  <worldbody>
    <body name="pelvis" pos="0 0 0.80">
      <freejoint name="root"/>
      <inertial pos="0 0 0.12" mass="17.0" diaginertia="0.45 0.40 0.12"/>
      <geom name="torso" type="box" pos="0 0 0.15" size="0.08 0.13 0.2"/>
      <body name="left_hip_pitch_link" pos="0 0.0645 -0.1027">
        <joint name="left_hip_pitch_joint" axis="0 1 0" range="-2.53 2.88" armature="0.01"/>
        <inertial pos="0 0.010 0" mass="1.35" diaginertia="1.8e-3 1.4e-3 1.6e-3"/>
        <body name="left_hip_roll_link" pos="0 0.052 -0.0305">
          <joint name="left_hip_roll_joint" axis="1 0 0" range="-0.52 2.97" armature="0.01"/>
          <inertial pos="0.02 0 -0.05" mass="1.52" diaginertia="2.5e-3 2.8e-3 1.9e-3"/>
          <body name="left_hip_yaw_link" pos="0.025 0 -0.1241">
            <joint name="left_hip_yaw_joint" axis="0 0 1" range="-2.76 2.76" armature="0.01"/>
            <inertial pos="-0.03 0 -0.08" mass="1.70" diaginertia="8.0e-3 8.5e-3 2.0e-3"/>
            <geom name="left_thigh" type="capsule" fromto="-0.01 0 -0.02 -0.07 0 -0.16" size="0.05"/>
            <body name="left_knee_link" pos="-0.0783 0.0021 -0.1773">
              <joint name="left_knee_joint" axis="0 1 0" range="-0.087 2.88" armature="0.01"/>
              <inertial pos="0 0 -0.13" mass="1.93" diaginertia="1.5e-2 1.5e-2 1.5e-3"/>
              <geom name="left_shank" type="capsule" fromto="0 0 -0.05 0 0 -0.24" size="0.04"/>
              <body name="left_ankle_pitch_link" pos="0 0 -0.3">
                <joint name="left_ankle_pitch_joint" axis="0 1 0" range="-0.87 0.52" armature="0.01"/>
                <inertial pos="0 0 0" mass="0.07" diaginertia="1.0e-5 1.0e-5 1.0e-5"/>
                <body name="left_ankle_roll_link" pos="0 0 -0.0176">
                  <joint name="left_ankle_roll_joint" axis="1 0 0" range="-0.26 0.26" armature="0.01"/>
                  <inertial pos="0.03 0 -0.02" mass="0.98" diaginertia="1.0e-3 3.5e-3 4.0e-3"/>
                  <geom name="left_foot" type="box" pos="0.035 0 -0.02" size="0.105 0.035 0.015"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_hip_pitch_link" pos="0 -0.0645 -0.1027">
        <joint name="right_hip_pitch_joint" axis="0 1 0" range="-2.53 2.88" armature="0.01"/>
        <inertial pos="0 -0.010 0" mass="1.35" diaginertia="1.8e-3 1.4e-3 1.6e-3"/>
        <body name="right_hip_roll_link" pos="0 -0.052 -0.0305">
          <joint name="right_hip_roll_joint" axis="1 0 0" range="-2.97 0.52" armature="0.01"/>
          <inertial pos="0.02 0 -0.05" mass="1.52" diaginertia="2.5e-3 2.8e-3 1.9e-3"/>
          <body name="right_hip_yaw_link" pos="0.025 0 -0.1241">
            <joint name="right_hip_yaw_joint" axis="0 0 1" range="-2.76 2.76" armature="0.01"/>
            <inertial pos="-0.03 0 -0.08" mass="1.70" diaginertia="8.0e-3 8.5e-3 2.0e-3"/>
            <geom name="right_thigh" type="capsule" fromto="-0.01 0 -0.02 -0.07 0 -0.16" size="0.05"/>
            <body name="right_knee_link" pos="-0.0783 -0.0021 -0.1773">
              <joint name="right_knee_joint" axis="0 1 0" range="-0.087 2.88" armature="0.01"/>
              <inertial pos="0 0 -0.13" mass="1.93" diaginertia="1.5e-2 1.5e-2 1.5e-3"/>
              <geom name="right_shank" type="capsule" fromto="0 0 -0.05 0 0 -0.24" size="0.04"/>
              <body name="right_ankle_pitch_link" pos="0 0 -0.3">
                <joint name="right_ankle_pitch_joint" axis="0 1 0" range="-0.87 0.52" armature="0.01"/>
                <inertial pos="0 0 0" mass="0.07" diaginertia="1.0e-5 1.0e-5 1.0e-5"/>
                <body name="right_ankle_roll_link" pos="0 0 -0.0176">
                  <joint name="right_ankle_roll_joint" axis="1 0 0" range="-0.26 0.26" armature="0.01"/>
                  <inertial pos="0.03 0 -0.02" mass="0.98" diaginertia="1.0e-3 3.5e-3 4.0e-3"/>
                  <geom name="right_foot" type="box" pos="0.035 0 -0.02" size="0.105 0.035 0.015"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
