<!--
  Booster T1, locomotion model for dribble: trunk with arms and waist merged (fixed), 2 head
  joints (yaw, pitch), 6 joints per leg in the T1 order (hip pitch, hip roll, hip yaw, knee,
  ankle pitch, ankle roll). Written by us from ../shared/reference/robot-facts.md:
  kinematic tree and limits §1.2 (BG-URDF-S), link inertials §1.3, armature §1.4 (BT),
  collision primitives §1.3. Z up, x forward, y left. Units SI.

  Trunk = Trunk + Waist + both arms (fixed): mass 19.4304 kg (BG-XML merged trunk) minus the head
  (H1 0.4439 + H2 0.6310) = 18.3555 kg; COM and inertia derived approximately from the BG-XML
  merged trunk by removing the head [derived, approximate].
  Joint actuation is explicit PD computed by the simulator (gains and torque limits in
  assets/t1/robot.toml); the <motor> actuators below only carry the torque ranges for MuJoCo.
-->
<mujoco model="booster_t1_dribble">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <default>
    <joint damping="0" frictionloss="0" limited="true"/>
    <geom contype="1" conaffinity="1" friction="1.0 0.005 0.0001" condim="3"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="50 50 0.1"/>
    <body name="Trunk" pos="0 0 0.72">
      <freejoint name="root"/>
      <inertial pos="0.0536 0 0.0735" mass="18.3555" diaginertia="0.45 0.32 0.20"/>
      <geom name="trunk_box" type="box" pos="0.06 0 0.12" size="0.075 0.1 0.15"/>
      <body name="H1" pos="0.0625 0 0.243">
        <joint name="AAHead_yaw" axis="0 0 1" range="-1.57 1.57" armature="0.001"/>
        <inertial pos="-0.0005 -0.0014 0.0574" mass="0.4439" diaginertia="2.24e-4 2.41e-4 1.50e-4"/>
        <body name="H2" pos="0 0 0.06185">
          <joint name="Head_pitch" axis="0 1 0" range="-0.35 1.22" armature="0.001"/>
          <inertial pos="0.0078 0.0013 0.0986" mass="0.6310" diaginertia="2.03e-3 1.92e-3 1.74e-3"/>
          <geom name="head" type="sphere" pos="0.01 0 0.11" size="0.08"/>
        </body>
      </body>
      <!-- left leg: the waist (fixed) puts the hip-pitch axes 0.1155 m below, 0.0625 m ahead -->
      <body name="Hip_Pitch_Left" pos="0.0625 0.106 -0.1155">
        <joint name="Left_Hip_Pitch" axis="0 1 0" range="-1.8 1.57" armature="0.0524"/>
        <inertial pos="0.0005 -0.0073 -0.0181" mass="1.021" diaginertia="1.81e-3 1.42e-3 1.29e-3"/>
        <body name="Hip_Roll_Left" pos="0 0 -0.02">
          <joint name="Left_Hip_Roll" axis="1 0 0" range="-0.2 1.57" armature="0.0478"/>
          <inertial pos="0.0011 0 -0.0538" mass="0.385" diaginertia="1.52e-3 1.74e-3 5.15e-4"/>
          <body name="Hip_Yaw_Left" pos="0 0 -0.081854">
            <joint name="Left_Hip_Yaw" axis="0 0 1" range="-1.0 1.0" armature="0.0478"/>
            <inertial pos="-0.0072 0.0002 -0.0892" mass="2.166" diaginertia="0.0251 0.0257 2.79e-3"/>
            <geom name="left_thigh" type="capsule" fromto="0 0 -0.03 -0.01 0 -0.11" size="0.05"/>
            <body name="Shank_Left" pos="-0.014 0 -0.134">
              <joint name="Left_Knee_Pitch" axis="0 1 0" range="0 2.34" armature="0.0636"/>
              <inertial pos="-0.0060 0.0003 -0.1243" mass="1.73" diaginertia="0.0346 0.0345 1.93e-3"/>
              <geom name="left_shank" type="capsule" fromto="0 0 -0.06 0 0 -0.19" size="0.045"/>
              <body name="Ankle_Cross_Left" pos="0 0 -0.28">
                <joint name="Left_Ankle_Pitch" axis="0 1 0" range="-0.87 0.35" armature="0.0679"/>
                <inertial pos="-0.0037 0 -0.0080" mass="0.073" diaginertia="1.2e-5 2.9e-5 2.5e-5"/>
                <body name="left_foot_link" pos="0 0.00025 -0.012">
                  <joint name="Left_Ankle_Roll" axis="1 0 0" range="-0.44 0.44" armature="0.0679"/>
                  <inertial pos="-0.0002 0 -0.0091" mass="0.685" diaginertia="2.21e-3 2.39e-3 2.67e-3"/>
                  <geom name="left_foot" type="box" pos="0.01 0 -0.015" size="0.1115 0.05 0.015"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- right leg: mirrored in y -->
      <body name="Hip_Pitch_Right" pos="0.0625 -0.106 -0.1155">
        <joint name="Right_Hip_Pitch" axis="0 1 0" range="-1.8 1.57" armature="0.0524"/>
        <inertial pos="0.0005 0.0073 -0.0181" mass="1.021" diaginertia="1.81e-3 1.42e-3 1.29e-3"/>
        <body name="Hip_Roll_Right" pos="0 0 -0.02">
          <joint name="Right_Hip_Roll" axis="1 0 0" range="-1.57 0.2" armature="0.0478"/>
          <inertial pos="0.0011 0 -0.0538" mass="0.385" diaginertia="1.52e-3 1.74e-3 5.15e-4"/>
          <body name="Hip_Yaw_Right" pos="0 0 -0.081854">
            <joint name="Right_Hip_Yaw" axis="0 0 1" range="-1.0 1.0" armature="0.0478"/>
            <inertial pos="-0.0072 -0.0002 -0.0892" mass="2.17" diaginertia="0.0251 0.0257 2.79e-3"/>
            <geom name="right_thigh" type="capsule" fromto="0 0 -0.03 -0.01 0 -0.11" size="0.05"/>
            <body name="Shank_Right" pos="-0.014 0 -0.134">
              <joint name="Right_Knee_Pitch" axis="0 1 0" range="0 2.34" armature="0.0636"/>
              <inertial pos="-0.0060 -0.0003 -0.1243" mass="1.79" diaginertia="0.0346 0.0345 1.93e-3"/>
              <geom name="right_shank" type="capsule" fromto="0 0 -0.06 0 0 -0.19" size="0.045"/>
              <body name="Ankle_Cross_Right" pos="0 0 -0.28">
                <joint name="Right_Ankle_Pitch" axis="0 1 0" range="-0.87 0.35" armature="0.0679"/>
                <inertial pos="-0.0037 0 -0.0080" mass="0.073" diaginertia="1.2e-5 2.9e-5 2.5e-5"/>
                <body name="right_foot_link" pos="0 -0.00025 -0.012">
                  <joint name="Right_Ankle_Roll" axis="1 0 0" range="-0.44 0.44" armature="0.0679"/>
                  <inertial pos="-0.0002 0 -0.0091" mass="0.685" diaginertia="2.21e-3 2.39e-3 2.67e-3"/>
                  <geom name="right_foot" type="box" pos="0.01 0 -0.015" size="0.1115 0.05 0.015"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <!-- the legs may touch each other only through the feet -->
    <exclude body1="Hip_Yaw_Left" body2="Hip_Yaw_Right"/>
    <exclude body1="Trunk" body2="Hip_Yaw_Left"/>
    <exclude body1="Trunk" body2="Hip_Yaw_Right"/>
  </contact>
  <actuator>
    <motor name="AAHead_yaw" joint="AAHead_yaw" ctrlrange="-7 7"/>
    <motor name="Head_pitch" joint="Head_pitch" ctrlrange="-7 7"/>
    <motor name="Left_Hip_Pitch" joint="Left_Hip_Pitch" ctrlrange="-45 45"/>
    <motor name="Left_Hip_Roll" joint="Left_Hip_Roll" ctrlrange="-30 30"/>
    <motor name="Left_Hip_Yaw" joint="Left_Hip_Yaw" ctrlrange="-30 30"/>
    <motor name="Left_Knee_Pitch" joint="Left_Knee_Pitch" ctrlrange="-60 60"/>
    <motor name="Left_Ankle_Pitch" joint="Left_Ankle_Pitch" ctrlrange="-24 24"/>
    <motor name="Left_Ankle_Roll" joint="Left_Ankle_Roll" ctrlrange="-15 15"/>
    <motor name="Right_Hip_Pitch" joint="Right_Hip_Pitch" ctrlrange="-45 45"/>
    <motor name="Right_Hip_Roll" joint="Right_Hip_Roll" ctrlrange="-30 30"/>
    <motor name="Right_Hip_Yaw" joint="Right_Hip_Yaw" ctrlrange="-30 30"/>
    <motor name="Right_Knee_Pitch" joint="Right_Knee_Pitch" ctrlrange="-60 60"/>
    <motor name="Right_Ankle_Pitch" joint="Right_Ankle_Pitch" ctrlrange="-24 24"/>
    <motor name="Right_Ankle_Roll" joint="Right_Ankle_Roll" ctrlrange="-15 15"/>
  </actuator>
</mujoco>
