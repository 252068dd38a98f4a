<!-- One hinge about z (gravity does not act on it) with a 0.1 kg·m² link: the PD step-response test. -->
<mujoco model="hinge">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <body name="link" pos="0 0 1">
      <joint name="hinge" axis="0 0 1" range="-3 3"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/>
    </body>
  </worldbody>
</mujoco>
