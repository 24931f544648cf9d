<!--
  Linear hydraulic dynamometer (Chipka et al. 2017; seed paper Fig. 1-2, 7), vertical.

  z is up. The drive cylinder (2.5 in bore, 1 in rod) stands on the base plate; its rod carries the
  inline load cell and the clevis; the FAM hangs from the crosshead anchor to the clevis as a
  spatial tendon, rope-limited at its rest length L0. Joint "piston" is the rod extension from
  mid-stroke, which equals the FAM contraction x (design.md 1).

  Nominal geometry is for L0 = 0.127 m and a 6 in stroke. famsim.rig edits this file through
  MjSpec for a scene: masses, stroke, friction, the crosshead height (so that the FAM is exactly
  L0 long at x = 0), the tendon range, and the user data that carry the FAM and cylinder
  parameters to famsim's MuJoCo callbacks. The file also loads on its own:
    python -m mujoco.viewer --mjcf=mjcf/dynamometer.xml
-->
<mujoco model="famsim dynamometer">
  <!-- fusestatic: frame, crosshead and load cell have no joint of their own; fused into their
       parents they cost nothing per step (~20 % of mj_step here). The clevis stays a body: the
       load-cell force sensor measures the force between it and its parent. -->
  <compiler angle="radian" meshdir="../assets" autolimits="true" fusestatic="true"/>
  <!-- Euler with contacts off: every geom is visual; the oil column is integrated stably because
       the chamber pressures are carried as psi = P/E + ln(V/V_mid) (famsim.hydraulics). -->
  <option timestep="1e-4" integrator="Euler">
    <flag contact="disable" autoreset="disable"/>
  </option>
  <size nuser_actuator="20"/>

  <visual>
    <global azimuth="135" elevation="-15"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
  </visual>
  <statistic center="0 0 0.35" extent="0.7"/>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.74 0.76 0.78"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="steel" rgba="0.62 0.64 0.68 1" specular="0.6" shininess="0.6"/>
    <material name="anodized" rgba="0.20 0.32 0.55 1" specular="0.4"/>
    <material name="chrome" rgba="0.85 0.86 0.88 1" specular="0.9" shininess="0.9"/>
    <material name="loadcell" rgba="0.78 0.60 0.16 1" specular="0.3"/>
    <material name="bladder" rgba="0.88 0.72 0.35 0.9"/>
    <material name="braid" rgba="0.15 0.15 0.15 1"/>
    <mesh name="barrel" file="barrel.stl"/>
    <mesh name="upright" file="upright.stl"/>
    <mesh name="crosshead" file="crosshead.stl"/>
    <mesh name="clevis" file="clevis.stl"/>
    <mesh name="fam_bladder" file="fam_bladder.stl"/>
  </asset>

  <default>
    <default class="rig">
      <geom contype="0" conaffinity="0" group="2"/>
      <site group="4" size="0.004" rgba="1 0.2 0.2 1"/>
      <default class="frame">
        <geom type="mesh" material="anodized"/>
      </default>
      <default class="moving">
        <geom type="cylinder" material="chrome"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.6 -0.6 1.2" dir="-0.5 0.5 -1"/>
    <geom name="floor" type="plane" size="0.6 0.6 0.01" material="floor" contype="0" conaffinity="0"/>

    <body name="frame" childclass="rig">
      <geom name="base_plate" type="box" size="0.2 0.12 0.015" pos="0 0 0.015" material="anodized"/>
      <geom name="upright_left" class="frame" mesh="upright" pos="0 -0.1 0.03"/>
      <geom name="upright_right" class="frame" mesh="upright" pos="0 0.1 0.03"/>
      <geom name="barrel" class="frame" mesh="barrel" pos="0 0 0.03" material="steel"/>
      <site name="barrel_top" pos="0 0 0.29"/>
    </body>

    <!-- Crosshead: its height is set by famsim.rig so that the FAM is L0 long at x = 0. -->
    <body name="crosshead" pos="0 0 0.554" childclass="rig">
      <geom name="crosshead" class="frame" mesh="crosshead"/>
      <site name="fam_anchor" pos="0 0 -0.01"/>
      <geom name="fam_bladder" type="mesh" mesh="fam_bladder" material="bladder" pos="0 0 -0.01"
            group="3"/>
    </body>

    <!-- Moving parts: piston + rod, load cell, clevis (m_p of design.md 5 in all). -->
    <body name="piston" pos="0 0 0.11" childclass="rig">
      <joint name="piston" type="slide" axis="0 0 1" range="-0.0762 0.0762"
             damping="1000" frictionloss="200" solreflimit="0.002 1"/>
      <geom name="piston_head" class="moving" size="0.0315 0.012" material="steel" mass="1.6"/>
      <geom name="rod" class="moving" size="0.0127 0.12" pos="0 0 0.132" mass="1.25"/>
      <site name="lvdt" pos="0 0 0"/>
      <body name="load_cell" pos="0 0 0.252">
        <geom name="load_cell" class="moving" size="0.025 0.0125" pos="0 0 0.0125"
              material="loadcell" mass="0.1"/>
        <body name="clevis" pos="0 0 0.025">
          <site name="load_cell" pos="0 0 0"/>
          <geom name="clevis" type="mesh" mesh="clevis" material="steel" mass="0.05"/>
          <site name="fam_clevis" pos="0 0 0.03"/>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- The FAM: a rope that cannot be stretched past L0 (length <= L0 <=> x >= 0 at the rod). -->
    <spatial name="fam" class="rig" range="0 0.127" width="0.0127" material="braid"
             solreflimit="0.002 1">
      <site site="fam_anchor"/>
      <site site="fam_clevis"/>
    </spatial>
  </tendon>

  <actuator>
    <!-- Servovalve + cylinder: act = (psi_A, psi_B, spool u, spool rate); ctrl = command (V). -->
    <general name="cylinder" joint="piston" dyntype="user" actdim="4" gainprm="0"
             biastype="user" ctrlrange="-10 10"/>
    <!-- FAM: ctrl = gauge pressure (Pa); tendon force from famsim.fam (Meller/Jenkins model). -->
    <general name="fam" tendon="fam" gainprm="0" biastype="user" ctrlrange="0 1e6"/>
  </actuator>

  <sensor>
    <!-- The load cell reads the interface force between load-cell body and clevis. -->
    <force name="load_cell" site="load_cell"/>
    <jointpos name="lvdt" joint="piston"/>
    <jointvel name="piston_vel" joint="piston"/>
    <tendonpos name="fam_length" tendon="fam"/>
  </sensor>
</mujoco>
