<?xml version="1.0"?>
<!-- An original 7-DoF serial arm for ccgp_torch: yaw/pitch joints alternating, offsets along z,
     collision geometry as capsules (cylinder + end sphere) around each link. -->
<robot name="arm_7dof">
  <link name="base"/>
  <link name="shoulder_yaw">
    <collision><origin xyz="0 0 0.050"/><geometry><cylinder radius="0.05" length="0.100"/></geometry></collision>
    <collision><origin xyz="0 0 0.100"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="shoulder_pitch">
    <collision><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.05" length="0.350"/></geometry></collision>
    <collision><origin xyz="0 0 0.350"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="upper_roll">
    <collision><origin xyz="0 0 0.050"/><geometry><cylinder radius="0.05" length="0.100"/></geometry></collision>
    <collision><origin xyz="0 0 0.100"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="elbow">
    <collision><origin xyz="0 0 0.150"/><geometry><cylinder radius="0.05" length="0.300"/></geometry></collision>
    <collision><origin xyz="0 0 0.300"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="fore_roll">
    <collision><origin xyz="0 0 0.050"/><geometry><cylinder radius="0.05" length="0.100"/></geometry></collision>
    <collision><origin xyz="0 0 0.100"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="wrist_pitch">
    <collision><origin xyz="0 0 0.050"/><geometry><cylinder radius="0.05" length="0.100"/></geometry></collision>
    <collision><origin xyz="0 0 0.100"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="wrist_roll">
    <collision><origin xyz="0 0 0.040"/><geometry><cylinder radius="0.05" length="0.080"/></geometry></collision>
    <collision><origin xyz="0 0 0.080"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="flange"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="shoulder_yaw"/><origin xyz="0 0 0.30"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="shoulder_yaw"/><child link="shoulder_pitch"/><origin xyz="0 0 0.100"/><axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="shoulder_pitch"/><child link="upper_roll"/><origin xyz="0 0 0.350"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="upper_roll"/><child link="elbow"/><origin xyz="0 0 0.100"/><axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="elbow"/><child link="fore_roll"/><origin xyz="0 0 0.300"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1"/>
  </joint>
  <joint name="j6" type="revolute">
    <parent link="fore_roll"/><child link="wrist_pitch"/><origin xyz="0 0 0.100"/><axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1"/>
  </joint>
  <joint name="j7" type="revolute">
    <parent link="wrist_pitch"/><child link="wrist_roll"/><origin xyz="0 0 0.100"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="50" velocity="1"/>
  </joint>
  <joint name="flange_joint" type="fixed"><parent link="wrist_roll"/><child link="flange"/><origin xyz="0 0 0.080"/></joint>
</robot>
