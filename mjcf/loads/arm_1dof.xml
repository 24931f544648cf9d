<!--
  A forearm on an elbow hinge, flexed by a FAM acting as a biceps.
  Upper arm fixed and vertical; elbow at z = 0.7 m; joint "elbow" is 0 with the forearm
  horizontal (elbow at 90 deg) and positive in flexion. Forearm 0.3 m, 1.2 kg, with a 0.4 kg hand
  (adult-like proportions); elbow damping 0.25 N m s/rad; flexion limits -80..+50 deg about the
  rest pose. The FAM runs from fam_origin on the upper arm to fam_insertion on the forearm 4 cm
  from the elbow (a biceps-like moment arm); famsim slides fam_origin along the arm so the FAM is
  exactly L0 long at rest, where gravity leaves the forearm hanging on it.
-->
<mujoco model="arm 1dof load">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="Euler"><flag contact="disable"/></option>
  <default>
    <default class="limb">
      <geom contype="0" conaffinity="0" group="2" type="capsule" rgba="0.85 0.72 0.6 1"/>
      <site group="4" size="0.005"/>
    </default>
  </default>
  <worldbody>
    <geom name="shoulder" class="limb" type="sphere" size="0.04" pos="0 0 1.0" rgba="0.2 0.32 0.55 1"/>
    <geom name="upper_arm" class="limb" fromto="0 0 1.0 0 0 0.7" size="0.03" mass="2"/>
    <site name="fam_origin" pos="0.035 0 0.98"/>
    <body name="forearm" pos="0 0 0.7" childclass="limb">
      <joint name="elbow" type="hinge" axis="0 -1 0" damping="0.25" range="-1.4 0.87"/>
      <geom name="forearm" fromto="0 0 0 0.3 0 0" size="0.025" mass="1.2"/>
      <geom name="hand" type="sphere" size="0.035" pos="0.32 0 0" mass="0.4"/>
      <site name="fam_insertion" pos="0.04 0 0.02"/>
    </body>
  </worldbody>
</mujoco>
