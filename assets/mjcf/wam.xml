<!--
  Barrett WAM 7-DOF (wrist version, libbarrett "wam7w"), written from scratch for iorac-mj
  from the public data collected in shared/spec/wam.md.

  Frames: the bodies link1..link7 ARE the standard (distal, Spong) DH frames 1..7 of spec §2
  at q = 0: body i sits at (a_i, 0, d_i) in body i-1, turned by Rx(alpha_i); its hinge is the
  DH axis z_{i-1} written in body-i coordinates (spec §11). Hence the libbarrett inertials
  (mass, COM and inertia about the COM, in DH frame i, spec §5.2) are used unchanged.

  World placement: the study's home pose g_st(0) = [[0,-1,0,0.61],[1,0,0,0.72],[0,0,1,2.376]]
  is reproduced by the tool site at q = 0: base plate at (0.61, 0.72, 1.12) m turned +90 deg
  about world z, shoulder (DH frame 0) 0.346 m above it, tool plate d7 = 0.060 m past the
  wrist centre (spec §3).

  Joint limits: Barrett manual Table 6 (spec §4). Armature: reflected total drive inertia
  (spec §6). Damping: reflected motor viscous friction (spec §7, approximate).
  Torque limits: Barrett continuous motor torque times transmission (spec §8).
  Contacts are disabled; visual geoms are massless (the explicit inertials define the dynamics).
  Parameter sets (nominal / perturbed test model) are applied in iorac_mj/robots/wam.py
  through mujoco.MjSpec.
-->
<mujoco model="barrett_wam7">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <default>
    <default class="wam">
      <joint type="hinge" limited="true"/>
      <geom type="capsule" contype="0" conaffinity="0" density="0" group="2" rgba="0.75 0.75 0.78 1"/>
      <site group="3" size="0.01"/>
      <motor gear="1" ctrllimited="true"/>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="wam" pos="0.61 0.72 1.12" quat="0.7071067811865476 0 0 0.7071067811865476">
      <geom name="base_geom" type="cylinder" fromto="0 0 0 0 0 0.30" size="0.09" rgba="0.25 0.25 0.28 1"/>
      <body name="frame0" pos="0 0 0.346">
        <site name="shoulder" pos="0 0 0"/>
        <body name="link1" quat="0.7071067811865476 -0.7071067811865476 0 0">
          <inertial pos="-0.00443 0.12189 -0.00066" mass="10.7677"
                    fullinertia="0.13488033 0.11328369 0.09046330 -0.00213041 -0.00012485 0.00068555"/>
          <joint name="j1" pos="0 0 0" axis="0 -1 0" range="-2.6 2.6" armature="0.2052" damping="1.27"/>
          <geom name="link1_geom" type="sphere" size="0.09"/>
          <body name="link2" quat="0.7071067811865476 0.7071067811865476 0 0">
            <inertial pos="-0.00237 0.03106 0.01542" mass="3.8749"
                      fullinertia="0.02140958 0.01377875 0.01558906 0.00027172 0.00002461 -0.00181920"/>
            <joint name="j2" pos="0 0 0" axis="0 1 0" range="-2.0 2.0" armature="0.1888" damping="1.15"/>
            <geom name="link2_geom" type="cylinder" fromto="0 -0.07 0 0 0.07 0" size="0.06"/>
            <body name="link3" pos="0.045 0 0.55" quat="0.7071067811865476 -0.7071067811865476 0 0">
              <inertial pos="-0.03826 0.20751 0.00003" mass="1.8023"
                        fullinertia="0.05911077 0.00324550 0.05927043 -0.00249612 0.00000738 -0.00001767"/>
              <joint name="j3" pos="-0.045 0.55 0" axis="0 -1 0" range="-2.8 2.8" armature="0.0669" damping="0.41"/>
              <geom name="link3_geom" fromto="-0.045 0.50 0 -0.045 0.03 0" size="0.045"/>
              <body name="link4" pos="-0.045 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                <inertial pos="0.00553408 0.00006822 0.11927695" mass="2.17266212"
                          fullinertia="0.01067491 0.01058659 0.00282036 0.00004503 -0.00135557 -0.00011002"/>
                <joint name="j4" pos="0.045 0 0" axis="0 1 0" range="-0.9 3.1" armature="0.0346" damping="0.23"/>
                <geom name="link4_elbow_geom" type="cylinder" fromto="0.045 -0.05 0 0.045 0.05 0" size="0.045"/>
                <geom name="link4_geom" fromto="0 0 0.03 0 0 0.27" size="0.04"/>
                <body name="link5" pos="0 0 0.30" quat="0.7071067811865476 -0.7071067811865476 0 0">
                  <inertial pos="0.00005483 0.02886286 0.00148493" mass="0.35655692"
                            fullinertia="0.00037112 0.00019434 0.00038209 -0.00000008 -0.00000003 -0.00001613"/>
                  <joint name="j5" pos="0 0.30 0" axis="0 -1 0" range="-4.76 1.24" armature="0.00323" damping="0.016"/>
                  <geom name="link5_geom" type="sphere" size="0.045"/>
                  <body name="link6" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <inertial pos="-0.00005923 -0.01686123 0.02419052" mass="0.40915886"
                              fullinertia="0.00054889 0.00023846 0.00045133 0.00000019 -0.00000010 -0.00004430"/>
                    <joint name="j6" pos="0 0 0" axis="0 1 0" range="-1.6 1.6" armature="0.00323" damping="0.016"/>
                    <geom name="link6_geom" type="cylinder" fromto="0 0 0.005 0 0 0.045" size="0.035"/>
                    <body name="link7" pos="0 0 0.060">
                      <inertial pos="0.00014836 0.00007252 -0.00335185" mass="0.07548270"
                                fullinertia="0.00003911 0.00003877 0.00007614 0.00000019 0 0"/>
                      <joint name="j7" pos="0 0 -0.060" axis="0 0 1" range="-3.0 3.0" armature="0.00032" damping="0.0027"/>
                      <geom name="link7_geom" type="cylinder" fromto="0 0 -0.012 0 0 0" size="0.04" rgba="0.2 0.2 0.2 1"/>
                      <site name="tool" pos="0 0 0"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor class="wam" name="m1" joint="j1" ctrlrange="-62.6 62.6"/>
    <motor class="wam" name="m2" joint="j2" ctrlrange="-84.2 84.2"/>
    <motor class="wam" name="m3" joint="j3" ctrlrange="-50.1 50.1"/>
    <motor class="wam" name="m4" joint="j4" ctrlrange="-26.8 26.8"/>
    <motor class="wam" name="m5" joint="j5" ctrlrange="-6.9 6.9"/>
    <motor class="wam" name="m6" joint="j6" ctrlrange="-6.9 6.9"/>
    <motor class="wam" name="m7" joint="j7" ctrlrange="-1.36 1.36"/>
  </actuator>

  <sensor>
    <jointpos name="q1" joint="j1"/>
    <jointpos name="q2" joint="j2"/>
    <jointpos name="q3" joint="j3"/>
    <jointpos name="q4" joint="j4"/>
    <jointpos name="q5" joint="j5"/>
    <jointpos name="q6" joint="j6"/>
    <jointpos name="q7" joint="j7"/>
  </sensor>
</mujoco>
