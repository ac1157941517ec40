<!--
  trunnion_ac_linuxcnc.xml - the AC trunnion of trunnion_ac.xml, unchanged (same bodies, joints,
  travel, masses, drives and sites), under the soft limits of trunnion_ac_linuxcnc.toml: a
  LinuxCNC-like hobby trunnion (20 mm/s, 300 mm/s^2 linear; 30 deg/s, 300 deg/s^2 rotary).
  Only the limits file differs; the model is included, not copied, so the two cannot drift.
-->
<mujoco model="trunnion_ac_linuxcnc">
  <include file="trunnion_ac.xml"/>
</mujoco>
