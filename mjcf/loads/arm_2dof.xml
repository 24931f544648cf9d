<!--
  Shoulder + elbow: the upper arm hangs from a shoulder hinge held by a PD position servo
  (kp 300 N m/rad, kv 30 N m s/rad, target 0 = vertical); the FAM crosses the elbow only, as a
  biceps from the upper arm to the forearm (4 cm moment arm). Dimensions as arm_1dof.xml.
  Shows that multi-joint loads work: the FAM's reaction swings the shoulder against its servo.
-->
<mujoco model="arm 2dof load">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="Euler"><flag contact="disable"/></option>
  <default>
    <default class="limb">
      <geom contype="0" conaffinity="0" group="2" type="capsule" rgba="0.85 0.72 0.6 1"/>
      <site group="4" size="0.005"/>
    </default>
  </default>
  <worldbody>
    <geom name="torso" class="limb" type="box" size="0.05 0.08 0.1" pos="0 0 1.08" rgba="0.2 0.32 0.55 1"/>
    <body name="upper_arm" pos="0 0 1.0" childclass="limb">
      <joint name="shoulder" type="hinge" axis="0 -1 0" damping="1.0" range="-1.0 1.0"/>
      <geom name="upper_arm" fromto="0 0 0 0 0 -0.3" size="0.03" mass="2"/>
      <site name="fam_origin" pos="0.035 0 -0.02"/>
      <body name="forearm" pos="0 0 -0.3">
        <joint name="elbow" type="hinge" axis="0 -1 0" damping="0.25" range="-1.4 0.87"/>
        <geom name="forearm" fromto="0 0 0 0.3 0 0" size="0.025" mass="1.2"/>
        <geom name="hand" type="sphere" size="0.035" pos="0.32 0 0" mass="0.4"/>
        <site name="fam_insertion" pos="0.04 0 0.02"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="shoulder_servo" joint="shoulder" kp="300" kv="30"/>
  </actuator>
</mujoco>
