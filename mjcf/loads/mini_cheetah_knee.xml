<!--
  The knee of MIT's Mini Cheetah (open-source Cheetah-Software, MiniCheetah.h, original
  parameters): on a test stand with the body and hip fixed, thigh (hip link) 0.209 m hanging
  down, shank (knee link) 0.195 m, 0.064 kg with its centre of mass 0.061 m below the knee and
  rotational inertia diag(245, 248, 6) 1e-6 kg m^2; the knee's 0.055 kg rotor (spin inertia
  63e-6 kg m^2) behind its 9.33:1 gearbox reflects 9.33^2 * 63e-6 = 5.48e-3 kg m^2 onto the joint
  (armature); joint damping 0.01 N m s/rad and dry friction 0.2 N m as in that file. The FAM
  replaces the knee motor: it runs down the front of the thigh from fam_origin to a 3 cm lever
  on the shank and turns the knee from straight (knee = 0, the rest pose) against gravity, the
  shank swinging forward (positive knee). A 2.25 kg payload at the foot, a quarter of the
  robot's 9 kg, stands in for the stance load the knee carries.
-->
<mujoco model="mini cheetah knee load">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="2e-4" integrator="Euler"><flag contact="disable"/></option>
  <default>
    <default class="leg">
      <geom contype="0" conaffinity="0" group="2" type="capsule" rgba="0.35 0.35 0.38 1"/>
      <site group="4" size="0.004"/>
    </default>
  </default>
  <worldbody>
    <geom name="stand" class="leg" type="box" size="0.06 0.05 0.03" pos="0 0 0.62" rgba="0.2 0.32 0.55 1"/>
    <geom name="hip_link" class="leg" fromto="0 0 0.6 0 0 0.391" size="0.018" mass="0.634"/>
    <site name="fam_origin" pos="0.025 0 0.58"/>
    <body name="knee_link" pos="0 0 0.391" childclass="leg">
      <joint name="knee" type="hinge" axis="0 -1 0" armature="5.48e-3" damping="0.01"
             frictionloss="0.2" range="-0.05 1.2"/>
      <inertial pos="0 0 -0.061" mass="0.064" diaginertia="245e-6 248e-6 6e-6"/>
      <geom name="knee_link" fromto="0 0 0 0 0 -0.195" size="0.01" rgba="0.6 0.6 0.62 1"/>
      <geom name="foot" type="sphere" size="0.018" pos="0 0 -0.195" rgba="0.1 0.1 0.1 1"/>
      <!-- Stance load on the stand: a quarter of the 9 kg robot's weight hung at the foot
           (its own body, so the shank keeps its CAD inertia). -->
      <body name="payload" pos="0 0 -0.215">
        <geom name="payload" type="cylinder" size="0.03 0.02" mass="2.25" rgba="0.55 0.25 0.25 1"/>
      </body>
      <geom name="lever" fromto="0 0 0 0.03 0 -0.01" size="0.006"/>
      <site name="fam_insertion" pos="0.03 0 -0.01"/>
    </body>
  </worldbody>
</mujoco>
