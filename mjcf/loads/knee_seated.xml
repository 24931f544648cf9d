<!--
  Seated knee extension: a FAM as a quadriceps lifts the shank and foot of a seated adult.
  Segment dimensions from Winter's anthropometric table (Biomechanics and Motor Control of Human
  Movement) for a 75 kg, 1.75 m adult: shank 0.0465 M = 3.5 kg, 0.246 H = 0.43 m, centre of mass
  0.433 of its length from the knee; foot 0.0145 M = 1.1 kg, ~0.45 m from the knee. Thigh fixed
  and horizontal; joint "knee" is 0 with the shank hanging vertical, positive in extension.
  The FAM runs along the thigh from fam_origin over a patella via site (5 cm in front of the
  knee) to the tibial tuberosity, fam_insertion. Knee damping 0.5 N m s/rad.
-->
<mujoco model="seated knee load">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="Euler"><flag contact="disable"/></option>
  <default>
    <default class="limb">
      <geom contype="0" conaffinity="0" group="2" type="capsule" rgba="0.85 0.72 0.6 1"/>
      <site group="4" size="0.005"/>
    </default>
  </default>
  <worldbody>
    <geom name="seat" class="limb" type="box" size="0.2 0.12 0.02" pos="-0.2 0 0.48" rgba="0.3 0.3 0.35 1"/>
    <geom name="thigh" class="limb" fromto="-0.42 0 0.55 0 0 0.55" size="0.06" mass="7.5"/>
    <site name="fam_origin" pos="-0.35 0 0.62"/>
    <site name="patella" pos="0.05 0 0.56"/>
    <body name="shank" pos="0 0 0.55" childclass="limb">
      <joint name="knee" type="hinge" axis="0 -1 0" damping="0.5" range="-0.1 1.5"/>
      <geom name="shank" fromto="0 0 0 0 0 -0.43" size="0.04" mass="3.5"/>
      <geom name="foot" type="box" size="0.12 0.045 0.03" pos="0.06 0 -0.45" mass="1.1"/>
      <site name="fam_insertion" pos="0.045 0 -0.07"/>
    </body>
  </worldbody>
</mujoco>
