<?xml version="1.0"?>
<!--
  Barrett WAM, 4-DOF configuration, with a 3-finger high-speed hand at the tool plate.

  The single source of truth for the arm's geometry and masses: Pinocchio loads this file,
  and the MuJoCo scene is compiled from it (catchmap.scene), never retyped.

  Kinematics: standard DH of the WAM 4-DOF (Barrett WAM arm manual, "WAM kinematics";
  libbarrett wam4.conf), a/alpha/d = J1 (0, -pi/2, 0), J2 (0, pi/2, 0),
  J3 (0.045, -pi/2, 0.55), J4 (-0.045, pi/2, 0), tool d = 0.35; J1 sits 0.346 m above the
  base plate. Written here as joint origins (every axis z), see catchmap DESIGN.md section 5.
  Joint limits: Barrett WAM arm manual (J1 +-2.6, J2 +-2.0, J3 +-2.8, J4 -0.9..3.1 rad).
  Link inertials: Barrett "WAM inertial specifications" (Sept 2008, libbarrett wam4.conf),
  converted to these link frames (COM in m, inertia about the COM in kg m^2).
  Joint effort/velocity attributes are required by URDF but unused: the arm's limits are
  catchmap.robot.PROFILES, selected by name.

  Hand: modelled on the 3-finger high-speed hand of the Ishikawa lab (Namiki, Imai,
  Ishikawa, Kaneko, "Development of a high-speed multifingered hand system", ICRA 2003:
  0.8 kg in all, a joint closes 180 deg in 0.1 s). Its geometry here is ours: a palm disc of
  radius 0.06 m and thickness 0.02 m on the tool plate, three two-link fingers on the
  palm's rim at 120 deg spacing; masses palm 0.5 kg + 3 x (0.06 + 0.04) kg = 0.8 kg.
  Finger joint q = 0 is open (finger flat, pointing radially outward); positive q closes it
  toward the palm normal.
  The catch point ("catch" frame) is where the centre of a held ball of radius 0.04 m sits:
  on the palm axis, 0.02 m (palm) + 0.04 m (ball) beyond the tool plate.
-->
<robot name="wam4">
  <mujoco>
    <!-- Keep fixed links as bodies (tool, palm, catch frames); inertia only from <inertial>. -->
    <compiler fusestatic="false" inertiafromgeom="false"
              balanceinertia="false" angle="radian"/>
  </mujoco>

  <link name="base_link">
    <collision>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="j1" type="revolute">
    <origin xyz="0 0 0.346" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="1000" velocity="100"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="-0.00443 -0.00066 -0.12189" rpy="0 0 0"/>
      <mass value="10.7677"/>
      <inertia ixx="0.134880" ixy="-0.000125" ixz="0.002130"
               iyy="0.090463" iyz="-0.000686" izz="0.113284"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.1" length="0.16"/></geometry>
    </collision>
  </link>

  <joint name="j2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="1000" velocity="100"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.00237 -0.01542 0.03106" rpy="0 0 0"/>
      <mass value="3.8749"/>
      <inertia ixx="0.021410" ixy="-0.000025" ixz="0.000272"
               iyy="0.015589" iyz="0.001819" izz="0.013779"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>

  <joint name="j3" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="1000" velocity="100"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.00674 0.00003 0.34249" rpy="0 0 0"/>
      <mass value="1.8023"/>
      <inertia ixx="0.059111" ixy="0.000007" ixz="0.002496"
               iyy="0.059270" iyz="0.000018" izz="0.003246"/>
    </inertial>
    <!-- Upper arm, shoulder to elbow. -->
    <collision>
      <origin xyz="0.02 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.4"/></geometry>
    </collision>
  </link>

  <joint name="j4" type="revolute">
    <origin xyz="0.045 0 0.55" rpy="-1.5707963267948966 0 0"/>
    <parent link="link3"/>
    <child link="link4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.1" effort="1000" velocity="100"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="-0.03405 -0.14054 -0.00003" rpy="0 0 0"/>
      <mass value="1.0651"/>
      <inertia ixx="0.018486" ixy="0.001609" ixz="0.000002"
               iyy="0.001975" iyz="-0.000005" izz="0.018917"/>
    </inertial>
    <!-- Forearm, elbow to tool plate (along -y of this frame). -->
    <collision>
      <origin xyz="-0.045 -0.17 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.26"/></geometry>
    </collision>
  </link>

  <joint name="tool_plate" type="fixed">
    <origin xyz="-0.045 -0.35 0" rpy="1.5707963267948966 0 0"/>
    <parent link="link4"/>
    <child link="tool"/>
  </joint>
  <link name="tool"/>

  <joint name="palm_mount" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="tool"/>
    <child link="palm"/>
  </joint>
  <link name="palm">
    <inertial>
      <!-- Palm with its finger motors: a 0.5 kg disc, radius 0.06 m, thickness 0.02 m. -->
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000467" ixy="0" ixz="0" iyy="0.000467" iyz="0" izz="0.0009"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.02"/></geometry>
    </collision>
  </link>

  <joint name="catch_point" type="fixed">
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <parent link="palm"/>
    <child link="catch"/>
  </joint>
  <link name="catch"/>

  <!--
    Fingers: base on the palm rim (radius 0.065 m, on the palm surface z = 0.02 m), frame
    turned about the palm axis so that its x points radially outward; joint axis -y, so
    positive angles lift the finger from flat toward the palm normal. Proximal 0.09 m,
    distal 0.06 m, cylinders of radius 0.01 m. Masses: proximal 0.06 kg, distal 0.04 kg
    (thin rods: I = m L^2 / 12 about the transverse axes).
  -->
  <joint name="f1_prox" type="revolute">
    <origin xyz="0.065 0 0.02" rpy="0 0 0"/>
    <parent link="palm"/>
    <child link="f1_proximal"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="3.1416" effort="10" velocity="31.5"/>
  </joint>
  <link name="f1_proximal">
    <inertial>
      <origin xyz="0.045 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="0.000003" ixy="0" ixz="0" iyy="0.0000405" iyz="0" izz="0.0000405"/>
    </inertial>
    <collision>
      <origin xyz="0.045 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.09"/></geometry>
    </collision>
  </link>
  <joint name="f1_dist" type="revolute">
    <origin xyz="0.09 0 0" rpy="0 0 0"/>
    <parent link="f1_proximal"/>
    <child link="f1_distal"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.5708" effort="10" velocity="31.5"/>
  </joint>
  <link name="f1_distal">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="0.000002" ixy="0" ixz="0" iyy="0.000012" iyz="0" izz="0.000012"/>
    </inertial>
    <collision>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.06"/></geometry>
    </collision>
  </link>

  <joint name="f2_prox" type="revolute">
    <origin xyz="-0.0325 0.05629165 0.02" rpy="0 0 2.0943951023931953"/>
    <parent link="palm"/>
    <child link="f2_proximal"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="3.1416" effort="10" velocity="31.5"/>
  </joint>
  <link name="f2_proximal">
    <inertial>
      <origin xyz="0.045 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="0.000003" ixy="0" ixz="0" iyy="0.0000405" iyz="0" izz="0.0000405"/>
    </inertial>
    <collision>
      <origin xyz="0.045 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.09"/></geometry>
    </collision>
  </link>
  <joint name="f2_dist" type="revolute">
    <origin xyz="0.09 0 0" rpy="0 0 0"/>
    <parent link="f2_proximal"/>
    <child link="f2_distal"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.5708" effort="10" velocity="31.5"/>
  </joint>
  <link name="f2_distal">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="0.000002" ixy="0" ixz="0" iyy="0.000012" iyz="0" izz="0.000012"/>
    </inertial>
    <collision>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.06"/></geometry>
    </collision>
  </link>

  <joint name="f3_prox" type="revolute">
    <origin xyz="-0.0325 -0.05629165 0.02" rpy="0 0 -2.0943951023931953"/>
    <parent link="palm"/>
    <child link="f3_proximal"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="3.1416" effort="10" velocity="31.5"/>
  </joint>
  <link name="f3_proximal">
    <inertial>
      <origin xyz="0.045 0 0" rpy="0 0 0"/>
      <mass value="0.06"/>
      <inertia ixx="0.000003" ixy="0" ixz="0" iyy="0.0000405" iyz="0" izz="0.0000405"/>
    </inertial>
    <collision>
      <origin xyz="0.045 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.09"/></geometry>
    </collision>
  </link>
  <joint name="f3_dist" type="revolute">
    <origin xyz="0.09 0 0" rpy="0 0 0"/>
    <parent link="f3_proximal"/>
    <child link="f3_distal"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.5708" effort="10" velocity="31.5"/>
  </joint>
  <link name="f3_distal">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="0.000002" ixy="0" ixz="0" iyy="0.000012" iyz="0" izz="0.000012"/>
    </inertial>
    <collision>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.01" length="0.06"/></geometry>
    </collision>
  </link>
</robot>
