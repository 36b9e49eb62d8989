<?xml version="1.0"?>
<!-- An original planar 3-link arm for ccgp_torch: revolute joints about z, links of 1.0, 0.8 and
     0.6 m along x, collision geometry as capsules (a cylinder with a sphere at each end). -->
<robot name="planar_arm_3">
  <link name="base"/>
  <link name="link1">
    <collision><origin xyz="0.5 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.05" length="1.0"/></geometry></collision>
    <collision><origin xyz="1.0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="link2">
    <collision><origin xyz="0.4 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.05" length="0.8"/></geometry></collision>
    <collision><origin xyz="0.8 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="link3">
    <collision><origin xyz="0.3 0 0" rpy="0 1.5707963 0"/><geometry><cylinder radius="0.04" length="0.6"/></geometry></collision>
    <collision><origin xyz="0.6 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="10" velocity="1"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="1.0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="10" velocity="1"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/><origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="10" velocity="1"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link3"/><child link="tip"/><origin xyz="0.6 0 0"/>
  </joint>
</robot>
