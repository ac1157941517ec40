<!--
  head_head.xml - a head-head 5-axis machine with a fork head (C then A on the spindle head).

  SI units (m, kg, s); angles in degrees. World frame = machine frame: +Z up, +Y towards the
  column, -Y towards the operator.

  Kinematic chains:
    column (fixed) -> x_saddle [slide X] -> y_ram [slide Y] -> z_head [slide Z]
                   -> c_head [hinge C about +Z] -> a_spindle [hinge A about the fork's +X,
                      through the pivot 0.260 m above the tool tip] -> tool (site tool_tip)
    work table (fixed, no joints) -> site workpiece

  +A turns the spindle right-handed about the fork's x: the tool axis leans towards -y of the
  fork. C has +-360 deg of travel (a cable-limited head: two turns in all), A +-110 deg.
  Sites (read by machine_sim.machine): tool_tip (centre of the tool's flat base, +z up the tool),
  spindle_nose (gauge line), workpiece (the work offset). One motor per axis, named after its
  joint, gear 1; travel limits are the joint ranges. ASSUMED: every dimension, mass, inertia,
  drive and friction value is a plausible choice for the class, not taken from a data sheet.
-->
<mujoco model="head_head">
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

    <!-- Bed and the fixed work table. -->
    <geom name="bed" type="box" pos="0 0.15 0.4" size="0.7 0.75 0.4" material="cast"/>
    <body name="work_table" pos="0 0 0.92">
      <geom name="table" type="box" size="0.35 0.25 0.03" material="table"/>
      <geom name="t_slot_0" type="box" pos="0 0 0.0295" size="0.34 0.007 0.001" material="slot"/>
      <geom name="vise" type="box" pos="0.03 -0.02 0.04" size="0.075 0.06 0.01" material="motor"/>
      <geom name="blank" type="box" pos="0.03 -0.02 0.07" size="0.06 0.05 0.02" material="part"/>
      <site name="workpiece" pos="0.03 -0.02 0.09" size="0.004"/>
    </body>

    <!-- Column (fixed) with the X guideways on its front face. -->
    <geom name="column" type="box" pos="0 0.72 1.45" size="0.36 0.14 0.65" material="enclosure"/>
    <geom name="x_rail_upper" type="box" pos="0 0.572 1.9" size="0.36 0.012 0.018" material="rail"/>
    <geom name="x_rail_lower" type="box" pos="0 0.572 1.6" size="0.36 0.012 0.018" material="rail"/>
    <geom name="x_motor" type="cylinder" pos="0.42 0.572 1.75" zaxis="1 0 0" size="0.05 0.07"
          material="motor"/>

    <body name="x_saddle" pos="0 0.53 1.75">
      <joint name="X" class="linear" axis="1 0 0" range="-0.4 0.4"
             armature="185" damping="2500" frictionloss="150"/>
      <inertial pos="0 0 0" mass="220" diaginertia="6.0 4.5 4.5"/>
      <geom name="saddle" type="box" size="0.2 0.03 0.2" material="slide"/>

      <body name="y_ram" pos="0 -0.05 0.05">
        <joint name="Y" class="linear" axis="0 1 0" range="-0.3 0.3"
               armature="185" damping="2500" frictionloss="150"/>
        <inertial pos="0 -0.25 0" mass="130" diaginertia="4.2 0.6 4.2"/>
        <geom name="ram" type="box" pos="0 -0.18 0" size="0.09 0.26 0.075" material="slide"/>
        <geom name="y_motor" type="cylinder" pos="0 0.1 0.03" zaxis="0 1 0" size="0.045 0.06"
              material="motor"/>

        <body name="z_head" pos="0 -0.48 0">
          <joint name="Z" class="linear" axis="0 0 1" range="-0.55 0.1"
                 armature="200" damping="2500" frictionloss="200"/>
          <inertial pos="0 0 0.05" mass="90" diaginertia="1.2 1.2 0.4"/>
          <geom name="head" type="box" pos="0 0 0.05" size="0.1 0.085 0.12" material="slide"/>
          <!-- Fork head: C turns the fork about +Z; A tilts the spindle in the fork about the
               fork's +X, through the pivot 0.26 m above the tool tip. -->
          <body name="c_head" pos="0 0 -0.08">
            <joint name="C" class="rotary" axis="0 0 1" range="-360 360"
                   armature="0.25" damping="20" frictionloss="10"/>
            <inertial pos="0 0 -0.06" mass="35" diaginertia="0.3 0.3 0.15"/>
            <geom name="c_housing" type="cylinder" size="0.1 0.03" material="cradle"/>
            <geom name="fork_left" type="box" pos="-0.11 0 -0.07" size="0.015 0.06 0.07"
                  material="cradle"/>
            <geom name="fork_right" type="box" pos="0.11 0 -0.07" size="0.015 0.06 0.07"
                  material="cradle"/>
            <body name="a_spindle" pos="0 0 -0.12">
              <joint name="A" class="rotary" axis="1 0 0" range="-110 110"
                     armature="0.2" damping="18" frictionloss="9"/>
              <inertial pos="0 0 -0.08" mass="30" diaginertia="0.25 0.25 0.05"/>
              <geom name="a_trunnion" type="cylinder" zaxis="1 0 0" size="0.05 0.095"
                    material="motor"/>
              <geom name="spindle_cartridge" type="cylinder" pos="0 0 -0.085" size="0.06 0.055"
                    material="spindle"/>
              <site name="spindle_nose" pos="0 0 -0.16" size="0.004"/>
              <!-- Tool holder and a 10 mm flat-end mill; gauge length 0.100 m. -->
              <geom name="tool_holder" type="cylinder" pos="0 0 -0.18" size="0.028 0.02"
                    material="holder"/>
              <geom name="tool_collet" type="cylinder" pos="0 0 -0.21" size="0.014 0.01"
                    material="holder"/>
              <geom name="tool" type="cylinder" pos="0 0 -0.24" size="0.005 0.02" material="tool"/>
              <site name="tool_tip" pos="0 0 -0.26" size="0.003"/>
            </body>
          </body>
        </body>
      </body>
    </body>

  </worldbody>

  <actuator>
    <motor name="X" joint="X" gear="1" ctrlrange="-12000 12000"/>
    <motor name="Y" joint="Y" gear="1" ctrlrange="-12000 12000"/>
    <motor name="Z" joint="Z" gear="1" ctrlrange="-15000 15000"/>
    <motor name="A" joint="A" gear="1" ctrlrange="-1200 1200"/>
    <motor name="C" joint="C" gear="1" ctrlrange="-1200 1200"/>
  </actuator>
</mujoco>
