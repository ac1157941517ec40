<!--
  nutating_b45.xml - a 5-axis machining centre with a nutating (swivel) table: B inclined 45 deg.

  SI units (m, kg, s); angles in degrees. World frame = machine frame: +Z up, +Y towards the
  column, -Y towards the operator.

  Kinematic chains:
    column (fixed) -> x_saddle [slide X] -> y_ram [slide Y] -> z_head [slide Z] -> tool_tip
    bed (fixed)    -> b_swivel [hinge B about (0, -1, 1)/sqrt 2, through (0, 0, 0.900) m: the
                      axis rises at 45 deg towards the operator]
                   -> c_table [hinge C about the table normal through (0, 0, 1.000) m at B = 0]
                   -> site workpiece

  At B = 0 the table is level; at B = 180 deg its normal points to -Y (towards the operator): the
  tool axis seen from the table tilts 0 to 90 deg, and no further (the nutating cone). B has
  +-180 deg of travel so that a path through the pole (B = 0) can change branch; C is continuous.
  Sites (read by machine_sim.machine): tool_tip (centre of the tool's flat base, +z up the tool),
  spindle_nose (gauge line), workpiece (the work offset). One motor per axis, named after its
  joint, gear 1; travel limits are the joint ranges. ASSUMED: every dimension, mass, inertia,
  drive and friction value is a plausible choice for the class, not taken from a data sheet.
-->
<mujoco model="nutating_b45">
  <compiler angle="degree" inertiafromgeom="false" autolimits="true"/>

  <!-- 2 kHz physics under a 1 kHz servo; no contacts: the testbed does not simulate cutting or
       collisions, and contact-free stepping keeps the servo dynamics exact and cheap. -->
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="-130" elevation="-22"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
    <quality shadowsize="4096"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.85 0.88 0.92" rgb2="0.45 0.5 0.58"
             width="256" height="256"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.55 0.55 0.55" rgb2="0.5 0.5 0.5"
             width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="8 8" reflectance="0.05"/>
    <material name="cast" rgba="0.82 0.84 0.86 1" specular="0.3"/>
    <material name="enclosure" rgba="0.93 0.93 0.9 1" specular="0.2"/>
    <material name="slide" rgba="0.25 0.42 0.62 1" specular="0.4"/>
    <material name="rail" rgba="0.35 0.36 0.38 1" specular="0.8" shininess="0.8"/>
    <material name="cradle" rgba="0.9 0.45 0.12 1" specular="0.4"/>
    <material name="table" rgba="0.58 0.6 0.63 1" specular="0.7" shininess="0.7"/>
    <material name="slot" rgba="0.15 0.15 0.16 1"/>
    <material name="motor" rgba="0.1 0.1 0.11 1" specular="0.5"/>
    <material name="spindle" rgba="0.7 0.71 0.73 1" specular="0.8" shininess="0.9"/>
    <material name="holder" rgba="0.3 0.3 0.32 1" specular="0.9" shininess="0.9"/>
    <material name="tool" rgba="0.95 0.8 0.2 1" specular="0.9" shininess="0.9"/>
    <material name="part" rgba="0.72 0.78 0.84 1" specular="0.5"/>
    <material name="marker" rgba="0.85 0.1 0.1 1"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <site group="4" rgba="1 0 1 1"/>
    <default class="linear">
      <joint type="slide"/>
    </default>
    <default class="rotary">
      <joint type="hinge"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="-1.5 -2.0 3.5" dir="0.45 0.6 -0.7" directional="true" castshadow="true"
           diffuse="0.5 0.5 0.5"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="floor"/>
    <camera name="overview" pos="-1.45 -1.75 1.85" xyaxes="0.78 -0.63 0 0.22 0.27 0.94"/>

    <!-- Bed and the fixed lower half of the swivel (a 45 deg wedge). -->
    <geom name="bed" type="box" pos="0 0.15 0.4" size="0.7 0.75 0.4" material="cast"/>
    <geom name="chip_pan" type="box" pos="0 -0.05 0.805" size="0.55 0.42 0.005" material="rail"/>
    <geom name="swivel_base" type="box" pos="0 0.05 0.83" size="0.22 0.2 0.03" material="cast"/>
    <geom name="swivel_bearing" type="cylinder" pos="0 0.04 0.86" axisangle="1 0 0 -45"
          size="0.17 0.03" material="cast"/>

    <!-- Column (fixed) with the X guideways on its front face. -->
    <geom name="column" type="box" pos="0 0.72 1.45" size="0.36 0.14 0.65" material="enclosure"/>
    <geom name="x_rail_upper" type="box" pos="0 0.572 1.9" size="0.36 0.012 0.018" material="rail"/>
    <geom name="x_rail_lower" type="box" pos="0 0.572 1.6" size="0.36 0.012 0.018" material="rail"/>
    <geom name="x_motor" type="cylinder" pos="0.42 0.572 1.75" zaxis="1 0 0" size="0.05 0.07"
          material="motor"/>

    <body name="x_saddle" pos="0 0.53 1.75">
      <joint name="X" class="linear" axis="1 0 0" range="-0.25 0.25"
             armature="185" damping="2500" frictionloss="150"/>
      <inertial pos="0 0 0" mass="220" diaginertia="6.0 4.5 4.5"/>
      <geom name="saddle" type="box" size="0.2 0.03 0.2" material="slide"/>
      <geom name="y_rail_left" type="box" pos="-0.12 -0.03 0.095" size="0.012 0.012 0.012"
            material="rail"/>
      <geom name="y_rail_right" type="box" pos="0.12 -0.03 0.095" size="0.012 0.012 0.012"
            material="rail"/>

      <body name="y_ram" pos="0 -0.05 0.05">
        <joint name="Y" class="linear" axis="0 1 0" range="-0.225 0.225"
               armature="185" damping="2500" frictionloss="150"/>
        <inertial pos="0 -0.25 0" mass="130" diaginertia="4.2 0.6 4.2"/>
        <geom name="ram" type="box" pos="0 -0.18 0" size="0.09 0.26 0.075" material="slide"/>
        <geom name="y_motor" type="cylinder" pos="0 0.1 0.03" zaxis="0 1 0" size="0.045 0.06"
              material="motor"/>
        <geom name="z_rail_left" type="box" pos="-0.06 -0.448 -0.02" size="0.012 0.012 0.12"
              material="rail"/>
        <geom name="z_rail_right" type="box" pos="0.06 -0.448 -0.02" size="0.012 0.012 0.12"
              material="rail"/>

        <body name="z_head" pos="0 -0.48 0">
          <joint name="Z" class="linear" axis="0 0 1" range="-0.55 0.0"
                 armature="200" damping="2500" frictionloss="200"/>
          <inertial pos="0 0 -0.05" mass="110" diaginertia="1.6 1.6 0.5"/>
          <geom name="head" type="box" size="0.1 0.085 0.17" material="slide"/>
          <geom name="spindle_motor" type="cylinder" pos="0 0 0.22" size="0.075 0.06"
                material="motor"/>
          <geom name="spindle_cartridge" type="cylinder" pos="0 0 -0.225" size="0.065 0.055"
                material="spindle"/>
          <site name="spindle_nose" pos="0 0 -0.28" size="0.004"/>
          <!-- Tool holder (5 mm) and a 10 mm flat-end mill; gauge length 0.100 m. -->
          <geom name="tool_holder" type="cylinder" pos="0 0 -0.3" size="0.028 0.02"
                material="holder"/>
          <geom name="tool_collet" type="cylinder" pos="0 0 -0.33" size="0.014 0.01"
                material="holder"/>
          <geom name="tool" type="cylinder" pos="0 0 -0.36" size="0.005 0.02" material="tool"/>
          <site name="tool_tip" pos="0 0 -0.38" size="0.003"/>
        </body>
      </body>
    </body>

    <!-- Swivel body: turns about the 45 deg B axis and carries the C table. -->
    <body name="b_swivel" pos="0 0 0.9">
      <joint name="B" class="rotary" axis="0 -1 1" range="-180 180"
             armature="0.5" damping="35" frictionloss="18"/>
      <inertial pos="0 0 0.04" mass="110" diaginertia="2.4 2.4 3.0"/>
      <geom name="swivel_disc" type="cylinder" pos="0 -0.02 0.02" axisangle="1 0 0 -45"
            size="0.16 0.02" material="cradle"/>
      <geom name="swivel_wedge" type="box" pos="0 0 0.05" size="0.15 0.12 0.035" material="cradle"/>
      <geom name="c_motor" type="cylinder" pos="0 0.12 0.05" zaxis="0 1 0" size="0.05 0.05"
            material="motor"/>

      <!-- Rotary table: C turns about the table normal through its centre. -->
      <body name="c_table" pos="0 0 0.1">
        <joint name="C" class="rotary" axis="0 0 1" limited="false"
               armature="0.08" damping="8" frictionloss="5"/>
        <inertial pos="0 0 0.01" mass="45" diaginertia="0.28 0.28 0.52"/>
        <geom name="table" type="cylinder" size="0.15 0.015" material="table"/>
        <geom name="t_slot_0" type="box" pos="0 0 0.0145" size="0.14 0.007 0.001" material="slot"/>
        <geom name="t_slot_1" type="box" pos="0 0 0.0145" size="0.007 0.14 0.001" material="slot"/>
        <geom name="c_marker" type="box" pos="0.135 0 0.016" size="0.01 0.004 0.002"
              material="marker"/>
        <geom name="vise" type="box" pos="0.02 0.015 0.025" size="0.07 0.055 0.01" material="motor"/>
        <geom name="blank" type="box" pos="0.02 0.015 0.055" size="0.055 0.045 0.02"
              material="part"/>
        <site name="workpiece" pos="0.02 0.015 0.075" size="0.004"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="X" joint="X" gear="1" ctrlrange="-12000 12000"/>
    <motor name="Y" joint="Y" gear="1" ctrlrange="-12000 12000"/>
    <motor name="Z" joint="Z" gear="1" ctrlrange="-15000 15000"/>
    <motor name="B" joint="B" gear="1" ctrlrange="-2500 2500"/>
    <motor name="C" joint="C" gear="1" ctrlrange="-600 600"/>
  </actuator>
</mujoco>
