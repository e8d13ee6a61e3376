<?xml version="1.0"?>
<!-- A planar hand of two identical three-link fingers (links 0.06, 0.05 and 0.04 m, 0.02 kg each, uniform
     thin rods along their x axis: centre of mass mid-link, Izz = Iyy = m l^2/12, Ixx = m r^2/2 for a 5 mm
     radius). Revolute joints about +z; motion in the x-y plane. Finger 1 root at the world origin,
     finger 2 root at (0.12, 0, 0). A massless "tip" link sits at the end of each link 3. -->
<robot name="three_link_planar">
  <link name="palm"/>
  <link name="finger1_link1">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.5000000000000004e-07" ixy="0" ixz="0" iyy="5.999999999999999e-06" iyz="0" izz="5.999999999999999e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.06"/></geometry>
    </visual>
  </link>
  <joint name="finger1_joint1" type="revolute">
    <parent link="palm"/><child link="finger1_link1"/>
    <origin xyz="0.0 0.0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <link name="finger1_link2">
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.5000000000000004e-07" ixy="0" ixz="0" iyy="4.166666666666667e-06" iyz="0" izz="4.166666666666667e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.05"/></geometry>
    </visual>
  </link>
  <joint name="finger1_joint2" type="revolute">
    <parent link="finger1_link1"/><child link="finger1_link2"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <link name="finger1_link3">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.5000000000000004e-07" ixy="0" ixz="0" iyy="2.6666666666666673e-06" iyz="0" izz="2.6666666666666673e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.04"/></geometry>
    </visual>
  </link>
  <joint name="finger1_joint3" type="revolute">
    <parent link="finger1_link2"/><child link="finger1_link3"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <link name="finger1_tip"/>
  <joint name="finger1_tip_joint" type="fixed">
    <parent link="finger1_link3"/><child link="finger1_tip"/>
    <origin xyz="0.04 0 0" rpy="0 0 0"/>
  </joint>
  <link name="finger2_link1">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.5000000000000004e-07" ixy="0" ixz="0" iyy="5.999999999999999e-06" iyz="0" izz="5.999999999999999e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.06"/></geometry>
    </visual>
  </link>
  <joint name="finger2_joint1" type="revolute">
    <parent link="palm"/><child link="finger2_link1"/>
    <origin xyz="0.12 0.0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <link name="finger2_link2">
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.5000000000000004e-07" ixy="0" ixz="0" iyy="4.166666666666667e-06" iyz="0" izz="4.166666666666667e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.05"/></geometry>
    </visual>
  </link>
  <joint name="finger2_joint2" type="revolute">
    <parent link="finger2_link1"/><child link="finger2_link2"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <link name="finger2_link3">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="2.5000000000000004e-07" ixy="0" ixz="0" iyy="2.6666666666666673e-06" iyz="0" izz="2.6666666666666673e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.005" length="0.04"/></geometry>
    </visual>
  </link>
  <joint name="finger2_joint3" type="revolute">
    <parent link="finger2_link2"/><child link="finger2_link3"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="100" velocity="100"/>
  </joint>
  <link name="finger2_tip"/>
  <joint name="finger2_tip_joint" type="fixed">
    <parent link="finger2_link3"/><child link="finger2_tip"/>
    <origin xyz="0.04 0 0" rpy="0 0 0"/>
  </joint>
</robot>
