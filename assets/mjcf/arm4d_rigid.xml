<!--
  Arm4D: 4-DOF stationary upper-limb exoskeleton of the IO-RAC study, "rigid" plant.
  Same kinematics, motors, damping, integrator (RK4, h = 0.002 s) and visual meshes as
  arm4d.xml, but each link is a physically consistent rigid body: its mass m_k and inertia
  tensor I_k (about the COM, link-frame axes, fullinertia = "Ixx Iyy Izz Ixy Ixz Iyz") sit at
  the COM c_k, and MuJoCo's own gravity (0, 0, -9.81) acts there. This is NOT the plant of
  the study (arm4d.xml reproduces the original equations, where mass and inertia sit at the
  joint point and only the weight acts at the COM); use it to see how much the original's
  inconsistency matters. Values: the spec's TRUE set (arm4d.md section 3, links 3 and 4
  with the original's full digits, see arm4d.xml); the loader
  iorac_mj.robots.arm4d.load(plant="rigid", params=...) can replace them.
-->
<mujoco model="arm4d_rigid">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" fusestatic="false" meshdir="../stl"/>

  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <default>
    <default class="arm4d">
      <joint type="hinge" damping="0.01" armature="0" frictionloss="0" limited="false"/>
      <motor gear="1" ctrllimited="false"/>
      <site size="0.012" group="4" rgba="1 0.5 0 1"/>
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" mass="0" density="0"/>
      </default>
      <default class="tetrahedron">
        <site size="0.008" group="5" rgba="0.9 0.1 0.9 1"/>
      </default>
    </default>
  </default>

  <asset>
    <mesh name="arm4d_base" file="arm4d_base.stl"/>
    <mesh name="arm4d_link1" file="arm4d_link1.stl"/>
    <mesh name="arm4d_link2" file="arm4d_link2.stl"/>
    <mesh name="arm4d_link3" file="arm4d_link3.stl"/>
    <mesh name="arm4d_link4" file="arm4d_link4.stl"/>
  </asset>

  <worldbody>
    <body name="base" childclass="arm4d">
      <geom name="base_visual" class="visual" mesh="arm4d_base" rgba="0.8 0.8 1 0.75"/>

      <!-- J1 at (50, 150 + 50 sqrt 3, 0) mm / 2; frame rotated Rz(-30 deg) -->
      <body name="link1" pos="0.025 0.11830127018922193 0" quat="0.9659258262890683 0 0 -0.25881904510252074">
        <inertial pos="-0.2553625 0.109992 -5.5e-06" mass="19.64325" fullinertia="1.98492125 6.5590785 8.4197225 -2.77470475 -5.575e-05 -1.45e-05"/>
        <joint name="j1" axis="0 1 0"/>
        <geom name="link1_visual" class="visual" mesh="arm4d_link1" rgba="0 1 1 0.75"/>
        <site name="com1" pos="-0.2553625 0.109992 -5.5e-06"/>

        <body name="link2" pos="-0.25 0.325 0">
          <inertial pos="-0.014562 0.085009 0.007247" mass="3.878" fullinertia="0.18293025 0.04992875 0.205835 -0.01068825 0.00899025 0.017543"/>
          <joint name="j2" axis="1 0 0"/>
          <geom name="link2_visual" class="visual" mesh="arm4d_link2" rgba="0 0 1 0.75"/>
          <site name="com2" pos="-0.014562 0.085009 0.007247"/>

          <body name="link3" pos="0.075 0.16 0">
            <inertial pos="-0.03462 0.09624 0.001515" mass="6.31975" fullinertia="0.39180443475 0.1119650765 0.45863260575 -0.11406219125 0.00142785825 -0.00287228875"/>
            <joint name="j3" axis="0 1 0"/>
            <geom name="link3_visual" class="visual" mesh="arm4d_link3" rgba="0 1 0 0.75"/>
            <site name="com3" pos="-0.03462 0.09624 0.001515"/>
            <!-- load tetrahedron (spec 5.2): centroid at the estimated COM, circumradius 0.25 m -->
            <site name="tet3_1" class="tetrahedron" pos="-0.2824396452319315 0.032891666666666666 -0.10999413019775792"/>
            <site name="tet3_2" class="tetrahedron" pos="0.12580864523193147 0.032891666666666666 -0.10999413019775792"/>
            <site name="tet3_3" class="tetrahedron" pos="-0.0783155 0.032891666666666666 0.24355926039551584"/>
            <site name="tet3_4" class="tetrahedron" pos="-0.0783155 0.366225 0.007857"/>

            <body name="link4" pos="-0.075 0.21 0">
              <inertial pos="0.08243 0.16204 -0.00266" mass="5.1755" fullinertia="0.90260592625 0.1809988955 1.06158597875 0.32750457525 -0.00365561925 -0.00573813925"/>
              <joint name="j4" axis="1 0 0"/>
              <geom name="link4_visual" class="visual" mesh="arm4d_link4" rgba="1 0 0 0.75"/>
              <site name="com4" pos="0.08243 0.16204 -0.00266"/>
              <site name="end" pos="0 0.2 0"/>
              <site name="tet4_1" class="tetrahedron" pos="-0.1964481452319315 -0.0058553333333333235 -0.11785113019775792"/>
              <site name="tet4_2" class="tetrahedron" pos="0.21180014523193147 -0.0058553333333333235 -0.11785113019775792"/>
              <site name="tet4_3" class="tetrahedron" pos="0.007676 -0.0058553333333333235 0.23570226039551584"/>
              <site name="tet4_4" class="tetrahedron" pos="0.007676 0.327478 0"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="j1" joint="j1" class="arm4d"/>
    <motor name="j2" joint="j2" class="arm4d"/>
    <motor name="j3" joint="j3" class="arm4d"/>
    <motor name="j4" joint="j4" class="arm4d"/>
  </actuator>
</mujoco>
