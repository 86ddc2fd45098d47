<?xml version="1.0"?>
<!-- UR5e-class 6-DOF arm for twinpick. Kinematics: Universal Robots' published standard DH
     parameters. Joint 1 origin = Tz(d1); joint i >= 2 origin = Tx(a_{i-1}) Rx(alpha_{i-1}) Tz(d_i),
     so link i's frame is DH frame i-1 moved d_i along its z and turned by q_i about it, and tool0
     (= wrist_3_link) is DH frame 6: FK(q) = prod_i Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i).
     Masses and centres of mass are UR's published values; inertias are solid-cylinder
     approximations; geometry is primitives only. Sources and approximations: models/README.md. -->
<robot name="ur5e">
  <material name="link"><color rgba="0.78 0.79 0.80 1"/></material>
  <material name="housing"><color rgba="0.20 0.25 0.31 1"/></material>
  <!-- base: the mounting cylinder the arm stands on, bottom face at z = 0 (DH frame 0 is at its bottom centre) -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.00803333" ixy="0" ixz="0" iyy="0.00803333" iyz="0" izz="0.01125"/>
    </inertial>
    <visual name="base">
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.085"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="base_collision">
      <origin xyz="0 0 0.0425" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.085"/></geometry>
    </collision>
  </link>
  <!-- joint 1 = Tz(d1 = 0.1625) -->
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="150"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 -0.00193 -0.02561" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.010436775" ixy="0" ixz="0" iyy="0.010436775" iyz="0" izz="0.0067698"/>
    </inertial>
    <visual name="shoulder_pan_housing">
      <origin xyz="0 0 -0.00625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1325"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="shoulder_pan_housing_collision">
      <origin xyz="0 0 -0.00625" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1325"/></geometry>
    </collision>
    <visual name="shoulder_lift_neck">
      <origin xyz="0 -0.037 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.074"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="shoulder_lift_neck_collision">
      <origin xyz="0 -0.037 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.074"/></geometry>
    </collision>
  </link>
  <!-- joint 2 = Tx(a1 = 0) Rx(alpha1 = pi/2) Tz(d2 = 0) -->
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="150"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.011748564" ixy="0" ixz="0" iyy="0.1271639695" iyz="0" izz="0.1271639695"/>
    </inertial>
    <visual name="shoulder_lift_housing">
      <origin xyz="0 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="shoulder_lift_housing_collision">
      <origin xyz="0 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
    <visual name="upper_arm_tube">
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.425"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="upper_arm_tube_collision">
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.425"/></geometry>
    </collision>
    <visual name="elbow_housing">
      <origin xyz="-0.425 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="elbow_housing_collision">
      <origin xyz="-0.425 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
    </collision>
  </link>
  <!-- joint 3 = Tx(a2 = -0.425) Rx(alpha2 = 0) Tz(d3 = 0) -->
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" effort="150"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.00288157" ixy="0" ixz="0" iyy="0.037922" iyz="0" izz="0.037922"/>
    </inertial>
    <visual name="elbow_output">
      <origin xyz="0 0 0.0135" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.117"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="elbow_output_collision">
      <origin xyz="0 0 0.0135" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.117"/></geometry>
    </collision>
    <visual name="forearm_tube">
      <origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.038" length="0.3922"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="forearm_tube_collision">
      <origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.038" length="0.3922"/></geometry>
    </collision>
    <visual name="wrist_1_base">
      <origin xyz="-0.3922 0 0.0175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.105"/></geometry>
      <material name="link"/>
    </visual>
    <collision name="wrist_1_base_collision">
      <origin xyz="-0.3922 0 0.0175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.105"/></geometry>
    </collision>
  </link>
  <!-- joint 4 = Tx(a3 = -0.3922) Rx(alpha3 = 0) Tz(d4 = 0.1333) -->
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.00233756" ixy="0" ixz="0" iyy="0.00233756" iyz="0" izz="0.00138713"/>
    </inertial>
    <visual name="wrist_1_housing">
      <origin xyz="0 0 -0.006" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.102"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="wrist_1_housing_collision">
      <origin xyz="0 0 -0.006" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.102"/></geometry>
    </collision>
    <visual name="wrist_2_neck">
      <origin xyz="0 -0.0255 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.051"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="wrist_2_neck_collision">
      <origin xyz="0 -0.0255 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.051"/></geometry>
    </collision>
  </link>
  <!-- joint 5 = Tx(a4 = 0) Rx(alpha4 = pi/2) Tz(d5 = 0.0997): xyz = Rx(alpha4) (0, 0, d5) -->
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.002218125" ixy="0" ixz="0" iyy="0.002218125" iyz="0" izz="0.00131625"/>
    </inertial>
    <visual name="wrist_2_housing">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="wrist_2_housing_collision">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
    </collision>
    <visual name="wrist_3_neck">
      <origin xyz="0 0.0275 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.055"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="wrist_3_neck_collision">
      <origin xyz="0 0.0275 0" rpy="-1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.055"/></geometry>
    </collision>
  </link>
  <!-- joint 6 = Tx(a5 = 0) Rx(alpha5 = -pi/2) Tz(d6 = 0.0996): xyz = Rx(alpha5) (0, 0, d6) -->
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="28"/>
    <dynamics damping="0.1" friction="0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.001159" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.000176987" ixy="0" ixz="0" iyy="0.000176987" iyz="0" izz="0.000256641"/>
    </inertial>
    <visual name="flange">
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.04"/></geometry>
      <material name="housing"/>
    </visual>
    <collision name="flange_collision">
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.04"/></geometry>
    </collision>
  </link>
  <!-- tool0: the flange frame (DH frame 6), z out of the flange -->
  <joint name="tool0_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool0">
  </link>
</robot>
