<?xml version="1.0"?>
<robot name="fuzz_arm">
  <link name="base">
    <collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>
  </link>
  <link name="upper">
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></visual>
    <collision><geometry><sphere radius="0.03"/></geometry></collision>
    <inertial><mass value="1.0"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="fore"/>
  <link name="slider"/>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="87" velocity="2.1"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0 0 0.2" rpy="0 1.5708 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="extend" type="prismatic">
    <parent link="fore"/><child link="slider"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.1" effort="10" velocity="0.5"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="slider"/><child link="tip"/><origin xyz="0.05 0 0" rpy="0 0 0"/>
  </joint>
</robot>
