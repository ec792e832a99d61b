<?xml version="1.0"?>
<!--
  JAKA Zu7 kinematic model for CEASE.
  Joint origins and limits: DESIGN.md section 9 (from the JAKA URDF in jaka_ros2); every joint revolute about its z.
  Collision geometry: one capsule per link. URDF has no capsule element, so each is written as a <cylinder>
  whose radius and length are those of the capsule's axis segment; cease_model.arm reads it back as a capsule
  (the segment inflated by the radius, hemispherical caps included). Radii are conservative envelopes.
-->
<robot name="jaka_zu7">
  <link name="base_link">
    <collision><origin xyz="0 0 0.060075" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.12015"/></geometry></collision>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="Link_1"/>
    <origin xyz="0 0 0.12015" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="200" velocity="3.14"/>
  </joint>
  <link name="Link_1">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.12"/></geometry></collision>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="Link_1"/><child link="Link_2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.48" upper="4.62" effort="200" velocity="3.14"/>
  </joint>
  <link name="Link_2">
    <collision><origin xyz="0.18 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.06" length="0.36"/></geometry></collision>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="Link_2"/><child link="Link_3"/>
    <origin xyz="0.360 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" effort="100" velocity="3.14"/>
  </joint>
  <link name="Link_3">
    <collision><origin xyz="0.151765 0 -0.057505" rpy="0 1.932989 0"/><geometry><cylinder radius="0.05" length="0.324589"/></geometry></collision>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="Link_3"/><child link="Link_4"/>
    <origin xyz="0.30353 0 -0.11501" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.48" upper="4.62" effort="50" velocity="3.14"/>
  </joint>
  <link name="Link_4">
    <collision><origin xyz="0 -0.05675 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.045" length="0.1135"/></geometry></collision>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="Link_4"/><child link="Link_5"/>
    <origin xyz="0 -0.1135 0" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="50" velocity="3.14"/>
  </joint>
  <link name="Link_5">
    <collision><origin xyz="0 0.0535 0" rpy="-1.5707963267948966 0 0"/><geometry><cylinder radius="0.045" length="0.107"/></geometry></collision>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="Link_5"/><child link="Link_6"/>
    <origin xyz="0 0.107 0" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="50" velocity="3.14"/>
  </joint>
  <link name="Link_6">
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.08"/></geometry></collision>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="Link_6"/><child link="tcp"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
</robot>
