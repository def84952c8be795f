<?xml version="1.0"?>
<!--
  Franka Emika Panda, written for glmm-sim from Franka's published modified-DH (Craig) table,
  joint limits and velocity limits (see ../README.md, "How panda.urdf was derived").
  Joint i's origin is RotX(alpha_i) * TransX(a_i) * TransZ(d_i) of row i of the DH table, written as
  xyz = (a_i, -sin(alpha_i) d_i, cos(alpha_i) d_i) and rpy = (alpha_i, 0, 0); every axis is the child z.
  Collision geometry is primitive (capsules, cylinders, boxes), sized to the real links; no meshes.
  Masses are Franka's published link masses; inertias are coarse diagonal placeholders
  (the arm is driven kinematically, so they do not affect the motion).
-->
<robot name="panda">
  <link name="panda_link0">
    <inertial><origin xyz="-0.04 0 0.05"/><mass value="2.92"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="-0.04 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.14"/></geometry></collision>
  </link>
  <link name="panda_link1">
    <inertial><origin xyz="0 -0.03 -0.1"/><mass value="2.74"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 -0.1915" rpy="0 0 0"/><geometry><capsule radius="0.06" length="0.2"/></geometry></collision>
  </link>
  <link name="panda_link2">
    <inertial><origin xyz="0 -0.07 0.03"/><mass value="2.74"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 -0.1 0" rpy="1.5707963267948966 0 0"/><geometry><capsule radius="0.06" length="0.16"/></geometry></collision>
  </link>
  <link name="panda_link3">
    <inertial><origin xyz="0.04 0.02 -0.07"/><mass value="2.38"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.02 0 -0.09" rpy="0 0 0"/><geometry><capsule radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="panda_link4">
    <inertial><origin xyz="-0.04 0.05 0.03"/><mass value="2.38"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="-0.04 0.06 0" rpy="1.5707963267948966 0 0"/><geometry><capsule radius="0.06" length="0.1"/></geometry></collision>
  </link>
  <link name="panda_link5">
    <inertial><origin xyz="0 0.04 -0.11"/><mass value="2.74"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 -0.19" rpy="0 0 0"/><geometry><capsule radius="0.06" length="0.16"/></geometry></collision>
    <collision><origin xyz="0 0.08 -0.17" rpy="0 0 0"/><geometry><capsule radius="0.03" length="0.1"/></geometry></collision>
  </link>
  <link name="panda_link6">
    <inertial><origin xyz="0.06 -0.01 0.01"/><mass value="1.55"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.044 0 0" rpy="0 1.5707963267948966 0"/><geometry><capsule radius="0.05" length="0.09"/></geometry></collision>
  </link>
  <link name="panda_link7">
    <inertial><origin xyz="0.01 0.01 0.08"/><mass value="0.54"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.08"/></geometry></collision>
  </link>
  <link name="panda_link8"/>
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0.04"/><mass value="0.73"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0017"/></inertial>
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.05 0.2 0.055"/></geometry></collision>
  </link>
  <link name="panda_leftfinger">
    <inertial><origin xyz="0 0.01 0.02"/><mass value="0.015"/><inertia ixx="2.4e-6" ixy="0" ixz="0" iyy="2.4e-6" iyz="0" izz="1e-6"/></inertial>
    <collision><origin xyz="0 0.006 0.0275" rpy="0 0 0"/><geometry><box size="0.02 0.012 0.055"/></geometry></collision>
  </link>
  <link name="panda_rightfinger">
    <inertial><origin xyz="0 -0.01 0.02"/><mass value="0.015"/><inertia ixx="2.4e-6" ixy="0" ixz="0" iyy="2.4e-6" iyz="0" izz="1e-6"/></inertial>
    <collision><origin xyz="0 -0.006 0.0275" rpy="0 0 0"/><geometry><box size="0.02 0.012 0.055"/></geometry></collision>
  </link>
  <link name="panda_hand_tcp"/>

  <joint name="panda_joint1" type="revolute">
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <parent link="panda_link0"/><child link="panda_link1"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link1"/><child link="panda_link2"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link2"/><child link="panda_link3"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link3"/><child link="panda_link4"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87" velocity="2.175"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link4"/><child link="panda_link5"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link5"/><child link="panda_link6"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link6"/><child link="panda_link7"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12" velocity="2.61"/>
  </joint>
  <joint name="panda_joint8" type="fixed">
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
    <parent link="panda_link7"/><child link="panda_link8"/>
  </joint>
  <joint name="panda_hand_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
    <parent link="panda_link8"/><child link="panda_hand"/>
  </joint>
  <joint name="panda_finger_joint1" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <parent link="panda_hand"/><child link="panda_leftfinger"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="100" velocity="0.2"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <parent link="panda_hand"/><child link="panda_rightfinger"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="100" velocity="0.2"/>
    <mimic joint="panda_finger_joint1"/>
  </joint>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
    <parent link="panda_hand"/><child link="panda_hand_tcp"/>
  </joint>
</robot>
