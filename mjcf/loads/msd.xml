<!--
  The seed paper's mass-spring-damper (eq. 12) as an MJCF load: a 5 kg mass on a vertical slide
  with a 125 N/m spring (free at x = 0) and a 50 N s/m damper (zeta = 1). The FAM pulls the mass
  up from site fam_origin (fixed) to site fam_insertion (on the mass). Must agree with famsim's
  analytic load of the same m, k, zeta.
-->
<mujoco model="msd load">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="Euler"><flag contact="disable"/></option>
  <default>
    <default class="load"><geom contype="0" conaffinity="0" group="2"/><site group="4" size="0.005"/></default>
  </default>
  <worldbody>
    <site name="fam_origin" pos="0 0 0.62"/>
    <geom name="ceiling" class="load" type="box" size="0.05 0.05 0.01" pos="0 0 0.63" rgba="0.2 0.32 0.55 1"/>
    <body name="mass" pos="0 0 0.45" childclass="load">
      <joint name="x" type="slide" axis="0 0 1" stiffness="125" springref="0" damping="50"/>
      <geom name="mass" type="cylinder" size="0.04 0.03" pos="0 0 -0.03" mass="5" rgba="0.55 0.25 0.25 1"/>
      <site name="fam_insertion"/>
    </body>
  </worldbody>
</mujoco>
