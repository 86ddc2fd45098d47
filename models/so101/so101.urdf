<?xml version="1.0"?>
<!-- SO-101-class 5-DOF servo arm with a jaw gripper (TheRobotStudio / LeRobot SO-101 follower),
     re-authored for twinpick: every link frame is parallel to the base frame at q = 0 (z up, x the
     reach direction), joint positions, axes and ranges are the published ones ("new calibration":
     q = 0 is the middle of each range), geometry is primitives only. Sources: models/README.md. -->
<robot name="so101">
  <material name="printed"><color rgba="0.95 0.75 0.15 1"/></material>
  <material name="servo"><color rgba="0.10 0.10 0.11 1"/></material>
  <material name="pad"><color rgba="0.20 0.20 0.22 1"/></material>
  <!-- base: origin on the table under the shoulder_pan axis -->
  <link name="base">
    <inertial>
      <origin xyz="-0.0251174 -5.19e-05 0.0334843" rpy="0 0 0"/>
      <mass value="0.147"/>
      <inertia ixx="0.000114686" ixy="-4.59787e-07" ixz="4.97151e-06" iyy="0.000136117" iyz="9.75275e-08" izz="0.000130364"/>
    </inertial>
    <visual name="base_plate">
      <origin xyz="-0.015 0 0.003" rpy="0 0 0"/>
      <geometry><box size="0.11 0.09 0.006"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="base_plate_collision">
      <origin xyz="-0.015 0 0.003" rpy="0 0 0"/>
      <geometry><box size="0.11 0.09 0.006"/></geometry>
    </collision>
    <visual name="base_housing">
      <origin xyz="-0.01 0 0.032" rpy="0 0 0"/>
      <geometry><box size="0.064 0.04 0.052"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="base_housing_collision">
      <origin xyz="-0.01 0 0.032" rpy="0 0 0"/>
      <geometry><box size="0.064 0.04 0.052"/></geometry>
    </collision>
    <visual name="shoulder_pan_servo">
      <origin xyz="-0.0125 0 0.0437" rpy="0 0 0"/>
      <geometry><box size="0.0452 0.0247 0.035"/></geometry>
      <material name="servo"/>
    </visual>
    <collision name="shoulder_pan_servo_collision">
      <origin xyz="-0.0125 0 0.0437" rpy="0 0 0"/>
      <geometry><box size="0.0452 0.0247 0.035"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pan" type="revolute">
    <parent link="base"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0.0624" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.91986" upper="1.91986" velocity="4.7171" effort="2.9"/>
    <dynamics damping="0.6" friction="0.052"/>
  </joint>
  <link name="shoulder">
    <inertial>
      <origin xyz="0.0307604 -1.66727e-05 0.0252713" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="8.3759e-05" ixy="-7.55525e-08" ixz="-1.16342e-06" iyy="8.10403e-05" iyz="-1.54663e-07" izz="2.39783e-05"/>
    </inertial>
    <visual name="shoulder_bracket">
      <origin xyz="0.012 0 0.011" rpy="0 0 0"/>
      <geometry><box size="0.062 0.042 0.018"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="shoulder_bracket_collision">
      <origin xyz="0.012 0 0.011" rpy="0 0 0"/>
      <geometry><box size="0.062 0.042 0.018"/></geometry>
    </collision>
    <visual name="shoulder_lift_servo">
      <origin xyz="0.0303992 0.0004 0.0417" rpy="0 0 0"/>
      <geometry><box size="0.0247 0.035 0.0452"/></geometry>
      <material name="servo"/>
    </visual>
    <collision name="shoulder_lift_servo_collision">
      <origin xyz="0.0303992 0.0004 0.0417" rpy="0 0 0"/>
      <geometry><box size="0.0247 0.035 0.0452"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0.0303992 -0.0182778 0.0542" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.74533" upper="1.74533" velocity="4.7171" effort="2.9"/>
    <dynamics damping="0.6" friction="0.052"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.00838224 0.0184089 0.0898471" rpy="0 0 0"/>
      <mass value="0.103"/>
      <inertia ixx="0.000147318" ixy="-8.97326e-09" ixz="-1.97819e-05" iyy="0.000142487" iyz="4.03016e-08" izz="4.08002e-05"/>
    </inertial>
    <visual name="upper_arm_beam">
      <origin xyz="0.014 0.0183 0.056285" rpy="0 0.243787 0"/>
      <geometry><box size="0.028 0.045 0.116"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="upper_arm_beam_collision">
      <origin xyz="0.014 0.0183 0.056285" rpy="0 0.243787 0"/>
      <geometry><box size="0.028 0.045 0.116"/></geometry>
    </collision>
    <visual name="elbow_flex_servo">
      <origin xyz="0.0155 0.0187 0.11257" rpy="0 0 0"/>
      <geometry><box size="0.0452 0.035 0.0247"/></geometry>
      <material name="servo"/>
    </visual>
    <collision name="elbow_flex_servo_collision">
      <origin xyz="0.0155 0.0187 0.11257" rpy="0 0 0"/>
      <geometry><box size="0.0452 0.035 0.0247"/></geometry>
    </collision>
  </link>
  <joint name="elbow_flex" type="revolute">
    <parent link="upper_arm"/>
    <child link="lower_arm"/>
    <origin xyz="0.028 0 0.11257" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.69" upper="1.69" velocity="4.7171" effort="2.9"/>
    <dynamics damping="0.6" friction="0.052"/>
  </joint>
  <link name="lower_arm">
    <inertial>
      <origin xyz="0.0980701 0.0182831 0.00324376" rpy="0 0 0"/>
      <mass value="0.104"/>
      <inertia ixx="2.87438e-05" ixy="-1.26409e-06" ixz="-7.41152e-06" iyy="0.00014529" iyz="-4.90188e-08" izz="0.000159844"/>
    </inertial>
    <visual name="lower_arm_beam">
      <origin xyz="0.057 0.0183 0.0026" rpy="0 0 0"/>
      <geometry><box size="0.09 0.045 0.023"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="lower_arm_beam_collision">
      <origin xyz="0.057 0.0183 0.0026" rpy="0 0 0"/>
      <geometry><box size="0.09 0.045 0.023"/></geometry>
    </collision>
    <visual name="wrist_flex_servo">
      <origin xyz="0.1224 0.0187 0.0052" rpy="0 0 0"/>
      <geometry><box size="0.0452 0.035 0.0247"/></geometry>
      <material name="servo"/>
    </visual>
    <collision name="wrist_flex_servo_collision">
      <origin xyz="0.1224 0.0187 0.0052" rpy="0 0 0"/>
      <geometry><box size="0.0452 0.035 0.0247"/></geometry>
    </collision>
  </link>
  <joint name="wrist_flex" type="revolute">
    <parent link="lower_arm"/>
    <child link="wrist"/>
    <origin xyz="0.1349 0 0.0052" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.65806" upper="1.65806" velocity="4.7171" effort="2.9"/>
    <dynamics damping="0.6" friction="0.052"/>
  </joint>
  <link name="wrist">
    <inertial>
      <origin xyz="0.0386143 0.0281156 0.000103312" rpy="0 0 0"/>
      <mass value="0.079"/>
      <inertia ixx="2.5391e-05" ixy="-3.6412e-06" ixz="1.7893e-08" iyy="2.1e-05" iyz="5.28128e-08" izz="3.68263e-05"/>
    </inertial>
    <visual name="wrist_cheek_horn">
      <origin xyz="0.024 -0.002 0" rpy="0 0 0"/>
      <geometry><box size="0.072 0.004 0.024"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="wrist_cheek_horn_collision">
      <origin xyz="0.024 -0.002 0" rpy="0 0 0"/>
      <geometry><box size="0.072 0.004 0.024"/></geometry>
    </collision>
    <visual name="wrist_cheek_idle">
      <origin xyz="0.0065 0.0385 0" rpy="0 0 0"/>
      <geometry><box size="0.037 0.004 0.024"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="wrist_cheek_idle_collision">
      <origin xyz="0.0065 0.0385 0" rpy="0 0 0"/>
      <geometry><box size="0.037 0.004 0.024"/></geometry>
    </collision>
    <visual name="wrist_bridge">
      <origin xyz="0.0187 0.01825 0" rpy="0 0 0"/>
      <geometry><box size="0.0124 0.0445 0.024"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="wrist_bridge_collision">
      <origin xyz="0.0187 0.01825 0" rpy="0 0 0"/>
      <geometry><box size="0.0124 0.0445 0.024"/></geometry>
    </collision>
    <visual name="wrist_roll_servo">
      <origin xyz="0.0424 0.0306 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.0452 0.0247"/></geometry>
      <material name="servo"/>
    </visual>
    <collision name="wrist_roll_servo_collision">
      <origin xyz="0.0424 0.0306 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.0452 0.0247"/></geometry>
    </collision>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist"/>
    <child link="gripper"/>
    <origin xyz="0.0611 0.0181 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.79253" upper="2.79253" velocity="4.7171" effort="2.9"/>
    <dynamics damping="0.6" friction="0.052"/>
  </joint>
  <!-- gripper: the wrist-roll link; carries the gripper servo and the fixed jaw (pad face at z = -0.0278) -->
  <link name="gripper">
    <inertial>
      <origin xyz="0.025187 0.000245138 0.000213627" rpy="0 0 0"/>
      <mass value="0.087"/>
      <inertia ixx="3.45059e-05" ixy="5.17847e-08" ixz="5.7352e-06" iyy="4.33657e-05" iyz="-3.35241e-07" izz="2.75087e-05"/>
    </inertial>
    <visual name="gripper_plate">
      <origin xyz="0.005 0 -0.002" rpy="0 0 0"/>
      <geometry><box size="0.008 0.036 0.068"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="gripper_plate_collision">
      <origin xyz="0.005 0 -0.002" rpy="0 0 0"/>
      <geometry><box size="0.008 0.036 0.068"/></geometry>
    </collision>
    <visual name="gripper_servo">
      <origin xyz="0.0234 0.0001 0.0077" rpy="0 0 0"/>
      <geometry><box size="0.0247 0.035 0.0452"/></geometry>
      <material name="servo"/>
    </visual>
    <collision name="gripper_servo_collision">
      <origin xyz="0.0234 0.0001 0.0077" rpy="0 0 0"/>
      <geometry><box size="0.0247 0.035 0.0452"/></geometry>
    </collision>
    <visual name="fixed_jaw_root">
      <origin xyz="0.0225 0 -0.02595" rpy="0 0 0"/>
      <geometry><box size="0.027 0.024 0.0201"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="fixed_jaw_root_collision">
      <origin xyz="0.0225 0 -0.02595" rpy="0 0 0"/>
      <geometry><box size="0.027 0.024 0.0201"/></geometry>
    </collision>
    <visual name="fixed_jaw_finger">
      <origin xyz="0.074 0 -0.0329" rpy="0 0 0"/>
      <geometry><box size="0.076 0.024 0.0062"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="fixed_jaw_finger_collision">
      <origin xyz="0.074 0 -0.0329" rpy="0 0 0"/>
      <geometry><box size="0.076 0.024 0.0062"/></geometry>
    </collision>
    <visual name="fixed_jaw_pad">
      <origin xyz="0.088 0 -0.0288" rpy="0 0 0"/>
      <geometry><box size="0.048 0.024 0.002"/></geometry>
      <material name="pad"/>
    </visual>
    <collision name="fixed_jaw_pad_collision">
      <origin xyz="0.088 0 -0.0288" rpy="0 0 0"/>
      <geometry><box size="0.048 0.024 0.002"/></geometry>
    </collision>
  </link>
  <!-- moving jaw: q = 0 closed (1 mm pad gap), q > 0 opens; gap(q) = 0.001 + 0.055 sin q + 0.041 (1 - cos q) m -->
  <joint name="gripper" type="revolute">
    <parent link="gripper"/>
    <child link="jaw"/>
    <origin xyz="0.0234 0.0188 0.0202" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.174533" upper="1.74533" velocity="4.7171" effort="2.9"/>
    <dynamics damping="0.6" friction="0.052"/>
  </joint>
  <!-- jaw: the moving jaw, pivoting on the gripper servo horn; its pad is a cylinder along the hinge axis -->
  <link name="jaw">
    <inertial>
      <origin xyz="0.0300244 -0.0192755 -0.00157495" rpy="0 0 0"/>
      <mass value="0.012"/>
      <inertia ixx="1.89032e-06" ixy="-1.09945e-07" ixz="3.19807e-07" iyy="5.28738e-06" iyz="5.90717e-09" izz="6.61427e-06"/>
    </inertial>
    <visual name="jaw_horn_plate">
      <origin xyz="0.007 0.0025 -0.001" rpy="0 0 0"/>
      <geometry><box size="0.034 0.004 0.022"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="jaw_horn_plate_collision">
      <origin xyz="0.007 0.0025 -0.001" rpy="0 0 0"/>
      <geometry><box size="0.034 0.004 0.022"/></geometry>
    </collision>
    <visual name="jaw_finger">
      <origin xyz="0.0375 -0.0135 -0.02675" rpy="0 0.683391 0"/>
      <geometry><box size="0.0451359 0.035 0.008"/></geometry>
      <material name="printed"/>
    </visual>
    <collision name="jaw_finger_collision">
      <origin xyz="0.0375 -0.0135 -0.02675" rpy="0 0.683391 0"/>
      <geometry><box size="0.0451359 0.035 0.008"/></geometry>
    </collision>
    <visual name="jaw_pad">
      <origin xyz="0.055 -0.0188 -0.041" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.006" length="0.024"/></geometry>
      <material name="pad"/>
    </visual>
    <collision name="jaw_pad_collision">
      <origin xyz="0.055 -0.0188 -0.041" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.006" length="0.024"/></geometry>
    </collision>
  </link>
  <!-- tool0: grasp centre 20 mm above the fixed pad (the middle of a 40 mm box), z = approach, x = closing direction -->
  <joint name="tool0_joint" type="fixed">
    <parent link="gripper"/>
    <child link="tool0"/>
    <origin xyz="0.089 0 -0.0078" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="tool0"/>
</robot>
