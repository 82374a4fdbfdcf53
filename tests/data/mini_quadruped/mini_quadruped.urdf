<?xml version="1.0"?>
<!-- mini_quadruped.urdf: the URDF twin of mini_quadruped.xml (same links, joints, masses, limits; see PROVENANCE). -->
<robot name="mini_quadruped_urdf">
  <link name="trunk">
    <inertial><origin xyz="0.01 0 0"/><mass value="6.0"/><inertia ixx="0.02" iyy="0.07" izz="0.08" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="meshes/shell.stl"/></geometry></visual>
    <collision><geometry><box size="0.36 0.12 0.1"/></geometry></collision>
  </link>
  <link name="lf_hip">
    <inertial><origin xyz="0 0.02 0"/><mass value="0.6"/><inertia ixx="0.0006" iyy="0.0005" izz="0.0004" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="lf_abad" type="revolute"><parent link="trunk"/><child link="lf_hip"/><origin xyz="0.17 0.05 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="lf_thigh">
    <inertial><origin xyz="0 0 -0.05"/><mass value="1.0"/><inertia ixx="0.004" iyy="0.004" izz="0.0006" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="lf_hip" type="revolute"><parent link="lf_hip"/><child link="lf_thigh"/><origin xyz="0 0.08 0"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="3.5" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="lf_calf">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="5e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.2"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="lf_knee" type="revolute"><parent link="lf_thigh"/><child link="lf_calf"/><origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.7" upper="-0.9" effort="35" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="rf_hip">
    <inertial><origin xyz="0 -0.02 0"/><mass value="0.6"/><inertia ixx="0.0006" iyy="0.0005" izz="0.0004" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rf_abad" type="revolute"><parent link="trunk"/><child link="rf_hip"/><origin xyz="0.17 -0.05 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="rf_thigh">
    <inertial><origin xyz="0 0 -0.05"/><mass value="1.0"/><inertia ixx="0.004" iyy="0.004" izz="0.0006" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rf_hip" type="revolute"><parent link="rf_hip"/><child link="rf_thigh"/><origin xyz="0 -0.08 0"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="3.5" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="rf_calf">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="5e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.2"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="rf_knee" type="revolute"><parent link="rf_thigh"/><child link="rf_calf"/><origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.7" upper="-0.9" effort="35" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="lh_hip">
    <inertial><origin xyz="0 0.02 0"/><mass value="0.6"/><inertia ixx="0.0006" iyy="0.0005" izz="0.0004" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="lh_abad" type="revolute"><parent link="trunk"/><child link="lh_hip"/><origin xyz="-0.17 0.05 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="lh_thigh">
    <inertial><origin xyz="0 0 -0.05"/><mass value="1.0"/><inertia ixx="0.004" iyy="0.004" izz="0.0006" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="lh_hip" type="revolute"><parent link="lh_hip"/><child link="lh_thigh"/><origin xyz="0 0.08 0"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="3.5" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="lh_calf">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="5e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.2"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="lh_knee" type="revolute"><parent link="lh_thigh"/><child link="lh_calf"/><origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.7" upper="-0.9" effort="35" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="rh_hip">
    <inertial><origin xyz="0 -0.02 0"/><mass value="0.6"/><inertia ixx="0.0006" iyy="0.0005" izz="0.0004" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rh_abad" type="revolute"><parent link="trunk"/><child link="rh_hip"/><origin xyz="-0.17 -0.05 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="rh_thigh">
    <inertial><origin xyz="0 0 -0.05"/><mass value="1.0"/><inertia ixx="0.004" iyy="0.004" izz="0.0006" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rh_hip" type="revolute"><parent link="rh_hip"/><child link="rh_thigh"/><origin xyz="0 -0.08 0"/><axis xyz="0 1 0"/><limit lower="-1.0" upper="3.5" effort="25" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
  <link name="rh_calf">
    <inertial><origin xyz="0 0 -0.1"/><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="5e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.2"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="rh_knee" type="revolute"><parent link="rh_thigh"/><child link="rh_calf"/><origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.7" upper="-0.9" effort="35" velocity="30"/><dynamics damping="0.1" friction="0.05"/></joint>
</robot>
