<!-- mini_quadruped: a small quadruped written for the UniLegs tests (tests/data/mini_quadruped/PROVENANCE).
     Joint names <leg>_<kind> (legs lf rf lh rh, kinds abad hip knee), torque motors with control ranges, a keyframe
     'home', and one visual mesh whose file is deliberately absent (meshes/shell.stl): the loaders drop it with a note. -->
<mujoco model="mini_quadruped">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005"/>
  <asset>
    <mesh name="shell" file="meshes/shell.stl"/>
  </asset>
  <default>
    <joint damping="0.1" armature="0.01" frictionloss="0.05"/>
    <default class="abad"><joint axis="1 0 0" range="-0.8 0.8"/></default>
    <default class="hip"><joint axis="0 1 0" range="-1.0 3.5"/></default>
    <default class="knee"><joint axis="0 1 0" range="-2.7 -0.9"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" group="2" mass="0"/></default>
    <default class="foot"><geom contype="0" conaffinity="1" condim="3" friction="1 0.005 0.0001" mass="0"/></default>
  </default>
  <worldbody>
    <body name="trunk" pos="0 0 0.32">
      <freejoint name="root"/>
      <inertial pos="0.01 0 0" mass="6.0" diaginertia="0.02 0.07 0.08"/>
      <geom name="trunk" type="box" size="0.18 0.06 0.05" contype="0" conaffinity="1" mass="0"/>
      <geom type="mesh" mesh="shell" class="visual"/>
      <site name="imu" pos="0 0 0.02"/>
      <body name="lf_hip" pos="0.17 0.05 0">
        <inertial pos="0 0.02 0" mass="0.6" diaginertia="0.0006 0.0005 0.0004"/>
        <joint name="lf_abad" class="abad"/>
        <geom type="cylinder" size="0.035 0.02" pos="0 0.04 0" quat="1 1 0 0" class="visual"/>
        <body name="lf_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.05" mass="1.0" diaginertia="0.004 0.004 0.0006"/>
          <joint name="lf_hip" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.018" class="visual"/>
          <body name="lf_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.2" diaginertia="0.001 0.001 0.00005"/>
            <joint name="lf_knee" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" class="visual"/>
            <geom name="lf_foot" type="sphere" size="0.02" pos="0 0 -0.2" class="foot"/>
          </body>
        </body>
      </body>
      <body name="rf_hip" pos="0.17 -0.05 0">
        <inertial pos="0 -0.02 0" mass="0.6" diaginertia="0.0006 0.0005 0.0004"/>
        <joint name="rf_abad" class="abad"/>
        <geom type="cylinder" size="0.035 0.02" pos="0 -0.04 0" quat="1 1 0 0" class="visual"/>
        <body name="rf_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.05" mass="1.0" diaginertia="0.004 0.004 0.0006"/>
          <joint name="rf_hip" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.018" class="visual"/>
          <body name="rf_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.2" diaginertia="0.001 0.001 0.00005"/>
            <joint name="rf_knee" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" class="visual"/>
            <geom name="rf_foot" type="sphere" size="0.02" pos="0 0 -0.2" class="foot"/>
          </body>
        </body>
      </body>
      <body name="lh_hip" pos="-0.17 0.05 0">
        <inertial pos="0 0.02 0" mass="0.6" diaginertia="0.0006 0.0005 0.0004"/>
        <joint name="lh_abad" class="abad"/>
        <geom type="cylinder" size="0.035 0.02" pos="0 0.04 0" quat="1 1 0 0" class="visual"/>
        <body name="lh_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.05" mass="1.0" diaginertia="0.004 0.004 0.0006"/>
          <joint name="lh_hip" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.018" class="visual"/>
          <body name="lh_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.2" diaginertia="0.001 0.001 0.00005"/>
            <joint name="lh_knee" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" class="visual"/>
            <geom name="lh_foot" type="sphere" size="0.02" pos="0 0 -0.2" class="foot"/>
          </body>
        </body>
      </body>
      <body name="rh_hip" pos="-0.17 -0.05 0">
        <inertial pos="0 -0.02 0" mass="0.6" diaginertia="0.0006 0.0005 0.0004"/>
        <joint name="rh_abad" class="abad"/>
        <geom type="cylinder" size="0.035 0.02" pos="0 -0.04 0" quat="1 1 0 0" class="visual"/>
        <body name="rh_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.05" mass="1.0" diaginertia="0.004 0.004 0.0006"/>
          <joint name="rh_hip" class="hip"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.018" class="visual"/>
          <body name="rh_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.2" diaginertia="0.001 0.001 0.00005"/>
            <joint name="rh_knee" class="knee"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.012" class="visual"/>
            <geom name="rh_foot" type="sphere" size="0.02" pos="0 0 -0.2" class="foot"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="lf_abad_motor" joint="lf_abad" ctrlrange="-25 25"/>
    <motor name="lf_hip_motor" joint="lf_hip" ctrlrange="-25 25"/>
    <motor name="lf_knee_motor" joint="lf_knee" ctrlrange="-35 35"/>
    <motor name="rf_abad_motor" joint="rf_abad" ctrlrange="-25 25"/>
    <motor name="rf_hip_motor" joint="rf_hip" ctrlrange="-25 25"/>
    <motor name="rf_knee_motor" joint="rf_knee" ctrlrange="-35 35"/>
    <motor name="lh_abad_motor" joint="lh_abad" ctrlrange="-25 25"/>
    <motor name="lh_hip_motor" joint="lh_hip" ctrlrange="-25 25"/>
    <motor name="lh_knee_motor" joint="lh_knee" ctrlrange="-35 35"/>
    <motor name="rh_abad_motor" joint="rh_abad" ctrlrange="-25 25"/>
    <motor name="rh_hip_motor" joint="rh_hip" ctrlrange="-25 25"/>
    <motor name="rh_knee_motor" joint="rh_knee" ctrlrange="-35 35"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0.30 1 0 0 0 0.1 0.8 -1.5 -0.1 0.8 -1.5 0.1 1.0 -1.5 -0.1 1.0 -1.5"/>
  </keyframe>
</mujoco>
