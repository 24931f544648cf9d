<!--
  The desired system of eq. 12 with no cylinder: the same FAM hangs from a fixed anchor and pulls
  a mass m on a vertical slide with a spring k (free length at x = 0) and a damper c.
  Joint "x" is the FAM contraction (up). famsim.rig sets m, k, c, L0 and the FAM's user data
  from the scene; the response of this model is the "desired" response of every emulation.
-->
<mujoco model="famsim direct-coupled mass-spring-damper">
  <compiler angle="radian" autolimits="true" fusestatic="true"/>
  <option timestep="1e-4" integrator="Euler">
    <flag contact="disable" autoreset="disable"/>
  </option>
  <size nuser_actuator="20"/>

  <default>
    <default class="load">
      <geom contype="0" conaffinity="0" group="2"/>
      <site group="4" size="0.004" rgba="1 0.2 0.2 1"/>
    </default>
  </default>

  <asset>
    <material name="mass" rgba="0.55 0.25 0.25 1"/>
    <material name="braid" rgba="0.15 0.15 0.15 1"/>
  </asset>

  <worldbody>
    <body name="anchor" pos="0 0 0.6" childclass="load">
      <geom name="anchor" type="box" size="0.05 0.05 0.01" rgba="0.2 0.32 0.55 1"/>
      <site name="fam_anchor" pos="0 0 -0.01"/>
    </body>
    <body name="mass" pos="0 0 0.463" childclass="load">
      <joint name="x" type="slide" axis="0 0 1" stiffness="125" springref="0" damping="250"/>
      <geom name="mass" type="cylinder" size="0.04 0.03" pos="0 0 -0.03" material="mass" mass="5"/>
      <site name="fam_clevis" pos="0 0 0"/>
    </body>
  </worldbody>

  <tendon>
    <spatial name="fam" class="load" range="0 0.127" width="0.0127" material="braid"
             solreflimit="0.002 1">
      <site site="fam_anchor"/>
      <site site="fam_clevis"/>
    </spatial>
  </tendon>

  <actuator>
    <general name="fam" tendon="fam" gainprm="0" biastype="user" ctrlrange="0 1e6"/>
  </actuator>

  <sensor>
    <jointpos name="x" joint="x"/>
    <tendonpos name="fam_length" tendon="fam"/>
  </sensor>
</mujoco>
