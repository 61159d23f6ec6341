<?xml version="1.0"?>
<!-- Clearpath Husky A200 + Neuromeka Indy7 + RealSense D435i (eye in hand) + 2D lidar.
     Kinematics from ../shared/ROBOT.md; simple boxes and cylinders for geometry, no meshes, no xacro.
     The base is moved kinematically by the simulator, so the wheels are fixed joints. -->
<robot name="indy7_husky">
  <material name="husky_yellow"><color rgba="0.95 0.75 0.05 1"/></material>
  <material name="dark_grey"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="light_grey"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="white"><color rgba="0.92 0.92 0.92 1"/></material>
  <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>
  <material name="bin_green"><color rgba="0.2 0.45 0.2 1"/></material>

  <!-- ===== Husky A200: base_link is 0.132 m above the ground ===== -->
  <!-- chassis: 0.070 to 0.318 m above the ground -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="36.452"/>
      <inertia ixx="0.6022" ixy="0" ixz="0" iyy="1.7386" iyz="0" izz="2.0296"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.061875" rpy="0 0 0"/>
      <geometry><box size="0.9874 0.5709 0.2475"/></geometry>
      <material name="husky_yellow"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.061875" rpy="0 0 0"/>
      <geometry><box size="0.9874 0.5709 0.2475"/></geometry>
    </collision>
  </link>
  <link name="front_left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.637"/>
      <inertia ixx="0.02467" ixy="0" ixz="0" iyy="0.04411" iyz="0" izz="0.02467"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
    </collision>
  </link>
  <joint name="front_left_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_left_wheel"/>
    <origin xyz="0.256 0.2854 0.03282" rpy="0 0 0"/>
  </joint>
  <link name="front_right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.637"/>
      <inertia ixx="0.02467" ixy="0" ixz="0" iyy="0.04411" iyz="0" izz="0.02467"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
    </collision>
  </link>
  <joint name="front_right_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_right_wheel"/>
    <origin xyz="0.256 -0.2854 0.03282" rpy="0 0 0"/>
  </joint>
  <link name="rear_left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.637"/>
      <inertia ixx="0.02467" ixy="0" ixz="0" iyy="0.04411" iyz="0" izz="0.02467"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_left_wheel"/>
    <origin xyz="-0.256 0.2854 0.03282" rpy="0 0 0"/>
  </joint>
  <link name="rear_right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.637"/>
      <inertia ixx="0.02467" ixy="0" ixz="0" iyy="0.04411" iyz="0" izz="0.02467"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.1651" length="0.1143"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_wheel_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_right_wheel"/>
    <origin xyz="-0.256 -0.2854 0.03282" rpy="0 0 0"/>
  </joint>
  <!-- the user plate; its surface (this frame) is 0.377 m above the ground -->
  <link name="top_plate">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0549" ixy="0" ixz="0" iyy="0.1072" iyz="0" izz="0.1611"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0297" rpy="0 0 0"/>
      <geometry><box size="0.8 0.5709 0.0594"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0297" rpy="0 0 0"/>
      <geometry><box size="0.8 0.5709 0.0594"/></geometry>
    </collision>
  </link>
  <joint name="top_plate_joint" type="fixed">
    <parent link="base_link"/>
    <child link="top_plate"/>
    <origin xyz="0.0812 0 0.245" rpy="0 0 0"/>
  </joint>
  <!-- harvest bin on the rear of the top plate: a fruit released above it is harvested -->
  <link name="fruit_bin">
    <inertial>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0193" ixy="0" ixz="0" iyy="0.0113" iyz="0" izz="0.0273"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><box size="0.34 0.46 0.14"/></geometry>
      <material name="bin_green"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <geometry><box size="0.34 0.46 0.14"/></geometry>
    </collision>
  </link>
  <joint name="fruit_bin_joint" type="fixed">
    <parent link="top_plate"/>
    <child link="fruit_bin"/>
    <origin xyz="-0.2 0 0" rpy="0 0 0"/>
  </joint>
  <!-- 2D lidar on a bracket at the front, 0.30 m above the ground -->
  <link name="laser">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.13"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.07"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.07"/></geometry>
    </collision>
  </link>
  <joint name="laser_joint" type="fixed">
    <parent link="base_link"/>
    <child link="laser"/>
    <origin xyz="0.535 0 0.168" rpy="0 0 0"/>
  </joint>
  <link name="laser_bracket">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.06 0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
  </link>
  <joint name="laser_bracket_joint" type="fixed">
    <parent link="base_link"/>
    <child link="laser_bracket"/>
    <origin xyz="0.51 0 0.123" rpy="0 0 0"/>
  </joint>

  <!-- ===== Indy7: every joint turns about its local z ===== -->
  <joint name="arm_mount" type="fixed">
    <parent link="base_link"/>
    <child link="link0"/>
    <origin xyz="0.39 0 0.248" rpy="0 0 0"/>
  </joint>
  <link name="link0">
    <inertial>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <mass value="1.67"/>
      <inertia ixx="0.0031843" ixy="0" ixz="0" iyy="0.0031843" iyz="0" izz="0.0046969"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.0775"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.03875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.0775"/></geometry>
    </collision>
  </link>
  <joint name="joint0" type="revolute">
    <parent link="link0"/>
    <child link="link1"/>
    <origin xyz="0 0 0.0775" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543262" upper="3.0543262" velocity="2.6179939" effort="431.97"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.03 0.12" rpy="0 0 0"/>
      <mass value="11.444"/>
      <inertia ixx="0.094222" ixy="0" ixz="0" iyy="0.094222" iyz="0" izz="0.028038"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.25"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.25"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.0545 0.222" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.07" length="0.109"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 -0.0545 0.222" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.07" length="0.109"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 -0.109 0.222" rpy="1.570796327 1.570796327 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543262" upper="3.0543262" velocity="2.6179939" effort="431.97"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.225 0 -0.015" rpy="0 0 0"/>
      <mass value="5.848"/>
      <inertia ixx="0.10395" ixy="0" ixz="0" iyy="0.10395" iyz="0" izz="0.010526"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.225 0 -0.0305" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.05" length="0.33"/></geometry>
      <material name="light_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.225 0 -0.0305" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.05" length="0.33"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="-0.45 0 -0.0305" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543262" upper="3.0543262" velocity="2.6179939" effort="197.23"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="-0.13 0 -0.05" rpy="0 0 0"/>
      <mass value="2.682"/>
      <inertia ixx="0.021791" ixy="0" ixz="0" iyy="0.021791" iyz="0" izz="0.0033525"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.16 0 -0.075" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.045" length="0.2"/></geometry>
      <material name="light_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.16 0 -0.075" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.045" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="-0.267 0 -0.075" rpy="-1.570796327 0 1.570796327"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543262" upper="3.0543262" velocity="3.1415927" effort="79.79"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 -0.04 0.05" rpy="0 0 0"/>
      <mass value="2.13"/>
      <inertia ixx="0.0050721" ixy="0" ixz="0" iyy="0.0050721" iyz="0" izz="0.0021566"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0415" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.083"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0415" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.083"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.057 0.083" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.045" length="0.114"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 -0.057 0.083" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.045" length="0.114"/></geometry>
    </collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 -0.114 0.083" rpy="1.570796327 1.570796327 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0543262" upper="3.0543262" velocity="3.1415927" effort="79.79"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="-0.08 0 0.04" rpy="0 0 0"/>
      <mass value="2.224"/>
      <inertia ixx="0.0085392" ixy="0" ixz="0" iyy="0.0085392" iyz="0" izz="0.0022518"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.024" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.024" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.084 0 0.069" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.04" length="0.168"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <origin xyz="-0.084 0 0.069" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.04" length="0.168"/></geometry>
    </collision>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="-0.168 0 0.069" rpy="-1.570796327 0 1.570796327"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.7524579" upper="3.7524579" velocity="3.1415927" effort="79.79"/>
  </joint>
  <!-- flange, gripper palm and two fingers either side of the tcp -->
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.383"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.05 0.09 0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.05 0.09 0.02"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0.039 0.065" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.039 0.065" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.039 0.065" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.039 0.065" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.05"/></geometry>
    </collision>
  </link>
  <!-- tool centre point: where a grasped fruit's centre sits -->
  <link name="tcp">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/>
    </inertial>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="link6"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
  </joint>

  <!-- ===== RealSense D435i beside the gripper, looking along the tcp z axis ===== -->
  <!-- REP 103: x along the view; the body lies behind the glass at x = 0 -->
  <link name="camera_link">
    <inertial>
      <origin xyz="-0.0125 0 0" rpy="0 0 0"/>
      <mass value="0.072"/>
      <inertia ixx="5e-05" ixy="0" ixz="0" iyy="5e-05" iyz="0" izz="5e-05"/>
    </inertial>
    <visual>
      <origin xyz="-0.0125 0 0" rpy="0 0 0"/>
      <geometry><box size="0.025 0.09 0.025"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <collision>
      <origin xyz="-0.0125 0 0" rpy="0 0 0"/>
      <geometry><box size="0.025 0.09 0.025"/></geometry>
    </collision>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="link6"/>
    <child link="camera_link"/>
    <origin xyz="-0.075 0 0.03" rpy="0 -1.570796327 0"/>
  </joint>
  <!-- z forward, x right, y down -->
  <link name="camera_color_optical_frame">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/>
    </inertial>
  </link>
  <joint name="camera_color_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_color_optical_frame"/>
    <origin xyz="0 0 0" rpy="-1.570796327 0 -1.570796327"/>
  </joint>
</robot>
