<?xml version="1.0"?>
<!-- The two-finger planar hand of Sec. VIII of "Object Manipulation under Hybrid Active/Passive Closure".
     Two identical fingers of two links; every link is 0.1 m long, 0.025 kg, a uniform thin rod along its
     x axis (centre of mass at mid-link, Izz = Iyy = m l^2/12; Ixx = m r^2/2 for a 5 mm radius so that the
     inertia is positive definite). Revolute joints about +z; motion in the x-y plane.
     Finger 1 root at the world origin, finger 2 root at (0.15, 0, 0). A massless "tip" link sits at the
     end of each link 2.
     Collision shapes (for contacts found from geometry): each link is a rod of radius 1e-7 m on its
     centre line and each tip a sphere of that radius, so that contacts found from geometry lie on
     the lines the paper draws (to 1e-7 m); a real finger's radius would move every contact point by
     that radius and the object with it. -->
<robot name="two_finger_planar">
  <link name="palm"/>
  <link name="finger1_link1">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="3.125e-07" ixy="0" ixz="0" iyy="2.0833333333333336e-05" iyz="0" izz="2.0833333333333336e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1e-07" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="finger1_link2">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="3.125e-07" ixy="0" ixz="0" iyy="2.0833333333333336e-05" iyz="0" izz="2.0833333333333336e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1e-07" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="finger1_tip">
    <collision>
      <geometry><sphere radius="1e-07"/></geometry>
    </collision>
  </link>
  <joint name="finger1_joint1" type="revolute">
    <parent link="palm"/><child link="finger1_link1"/>
    <origin xyz="0.0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <joint name="finger1_joint2" type="revolute">
    <parent link="finger1_link1"/><child link="finger1_link2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <joint name="finger1_tip_joint" type="fixed">
    <parent link="finger1_link2"/><child link="finger1_tip"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="finger2_link1">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="3.125e-07" ixy="0" ixz="0" iyy="2.0833333333333336e-05" iyz="0" izz="2.0833333333333336e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1e-07" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="finger2_link2">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.025"/>
      <inertia ixx="3.125e-07" ixy="0" ixz="0" iyy="2.0833333333333336e-05" iyz="0" izz="2.0833333333333336e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="1e-07" length="0.1"/></geometry>
    </collision>
  </link>
  <link name="finger2_tip">
    <collision>
      <geometry><sphere radius="1e-07"/></geometry>
    </collision>
  </link>
  <joint name="finger2_joint1" type="revolute">
    <parent link="palm"/><child link="finger2_link1"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <joint name="finger2_joint2" type="revolute">
    <parent link="finger2_link1"/><child link="finger2_link2"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <joint name="finger2_tip_joint" type="fixed">
    <parent link="finger2_link2"/><child link="finger2_tip"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
