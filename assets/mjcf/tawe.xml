<!--
  TAWE wrist exoskeleton closed onto the human hand (IO-RAC study; spec tawe.md).

  Frames, offsets, joint zero offsets, masses, COMs and inertias are those of spec §4–§5
  (metres, kilograms). The forearm is fixed to the world; the world frame is the forearm
  IMU frame (+y distal, +z up).

  Wrist ("option B" of spec §7): four hinges at the wrist centre, z(a1) x(c1) z(a2) x(c2),
  with the equalities a2 = a1 and c2 = c1. MuJoCo composes the joints of one body by
  right-multiplication, so the hand rotation is R_z(a) R_x(c) R_z(a) R_x(c): the study's
  two identical radiocarpal/midcarpal rotations in series (spec §2.3). This realises the
  study's supination–pronation coupling (constraint 7) exactly and natively; the study's
  coordinates (q_RUD, q_FE, q_SP) are the z-y-x Euler angles of that rotation and are
  computed by iorac_mj.robots.tawe.wrist_angles. Option A (three Euler hinges plus a
  constraint MuJoCo cannot express) would need a Python-side constraint or a penalty.
  The four hinges move one rigid body, so one hinge motion leaves the hand still and has
  no inertia: each wrist hinge carries an armature of 1e-10 kg m^2 to keep MuJoCo's
  inertia matrix invertible (no force acts along that motion; effect on the reduced
  inertia ~1e-8 relative).

  Load the model through iorac_mj.robots.tawe.load: it also corrects two compiled
  constants that set the equality regularisation (the wrist hinges' inverse-inertia
  estimate, ~1/armature otherwise, and a global 1e-4 factor for a stiff solve). The raw
  file compiles and runs, with softer equalities (preserved accelerations off by up to
  a few percent).

  Hand damping: the study damps the Euler-angle rates (b1 = 0.1 N m s/rad on q_RUD, q_FE,
  q_SP), which are nonlinear in the hinge rates. It is realised by the three fixed tendons
  below (damping b1 each): a fixed tendon's velocity is sum_j coef_j * qvel_j, so with the
  coefficients set to the rows of the wrist-angle Jacobian G = d(q_RUD, q_FE, q_SP)/d(hinges)
  the passive force is exactly -b1 G^T G qvel. The coefficients here are G at q = 0;
  iorac_mj.robots.tawe refreshes them: exact G at an evaluated state (TawePlant.forward),
  G at the predicted mid-step pose before every step (second-order in h; ~1e-9 rad from
  per-stage exact damping after seconds of motion, tests/test_tawe_model.py).

  Human inputs (spec §5.3): u_RUD is a torque about the z axis of the fixed wrist base frame
  on the hand, u_FE a torque about the hand's own x axis. Both are site-transmission motors,
  so MuJoCo evaluates their generalized forces at every RK4 stage.

  The loop is closed by a weld between the hand's IMU2 site and the exoskeleton's ExoIMU2
  site (orientations coincide when the chain is closed; ExoIMU2 carries the transpose of the
  hand adjust rotation, spec §4 frame 20). Equality impedance: see the "closure" default.
-->
<mujoco model="tawe">
  <compiler angle="radian" meshdir="../stl" inertiafromgeom="false" autolimits="true"/>

  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.8067" solver="Newton"
          iterations="50" tolerance="1e-14">
    <flag contact="disable"/>
  </option>

  <default>
    <default class="tawe">
      <geom type="mesh" contype="0" conaffinity="0" group="2" density="0"/>
      <site group="4" size="0.004" rgba="0.9 0.2 0.2 1"/>
      <default class="human">
        <geom rgba="0.85 0.70 0.60 1"/>
      </default>
      <default class="exo">
        <geom rgba="0.25 0.30 0.38 1"/>
        <!-- b2 = 0.05 N m s/rad on every exoskeleton joint (spec §5.2) -->
        <joint type="hinge" damping="0.05" limited="false"/>
      </default>
      <default class="wrist">
        <joint type="hinge" damping="0" armature="1e-10" limited="false"/>
      </default>
      <default class="closure">
        <!-- Reference dynamics: timeconst 4 ms (= 2 steps, MuJoCo's "refsafe" floor),
             critical damping; impedance 0.9999 everywhere. MuJoCo 4's reference
             acceleration contains the J-dot qvel term, so on the manifold the loop is held
             by the solve itself; iorac_mj.robots.tawe.load additionally scales the
             regularisation (see EQUALITY_REGULARISATION_SCALE there). Measured in
             tests/test_tawe_model.py: closure < 1e-8 m / 1e-7 rad in experiment-like
             motion; the residual rate (≤ ~1e-5 m/s, rad/s) is RK4 truncation error. -->
        <equality solref="0.004 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
      </default>
      <default class="frame_site">
        <site size="0.003" rgba="0.2 0.6 0.9 1"/>
      </default>
    </default>
  </default>

  <asset>
    <mesh name="tawe_forearm" file="tawe_forearm.stl"/>
    <mesh name="tawe_hand" file="tawe_hand.stl"/>
    <mesh name="tawe_exo_base" file="tawe_exo_base.stl"/>
    <mesh name="tawe_pan" file="tawe_pan.stl"/>
    <mesh name="tawe_link1" file="tawe_link1.stl"/>
    <mesh name="tawe_link2" file="tawe_link2.stl"/>
    <mesh name="tawe_link3" file="tawe_link3.stl"/>
    <mesh name="tawe_link4" file="tawe_link4.stl"/>
    <mesh name="tawe_attach" file="tawe_attach.stl"/>
  </asset>

  <worldbody>
    <!-- ArmIMU1Frame (frame 2) = world -->
    <body name="forearm" childclass="tawe">
      <geom name="forearm" class="human" mesh="tawe_forearm"/>
      <site name="IMU1" class="frame_site"/>

      <!-- ArmBaseDevFrame (frame 3): wrist centre, YPR [-10, 15, 5] deg -->
      <body name="wrist_base" pos="-0.00628 0.070 -0.041"
            quat="0.9862358505 -0.09199967716 0.1261365852 0.05444693224">
        <site name="wrist_base" class="frame_site"/>

        <!-- ArmDevFlexFrame (frame 4): the rotated wrist = hand frame -->
        <body name="hand">
          <joint name="wrist_rud1" class="wrist" axis="0 0 1"/>
          <joint name="wrist_fe1" class="wrist" axis="1 0 0"/>
          <joint name="wrist_rud2" class="wrist" axis="0 0 1"/>
          <joint name="wrist_fe2" class="wrist" axis="1 0 0"/>
          <site name="hand_frame" class="frame_site"/>
          <!-- ArmIMU2Frame (frame 5), dorsum attachment point -->
          <site name="IMU2" pos="-0.0010113746 0.0619873505 0.02798"/>

          <!-- ArmIMU2AdjustFrame (frame 6): hand CAD / inertia / uncertain-body frame -->
          <body name="hand_adjust" pos="-0.0010113746 0.0619873505 0.02798"
                quat="0.9961946981 0 0 -0.08715574275">
            <inertial pos="-0.01538 0.01649 -0.02805" mass="0.656"
                      fullinertia="0.001481904 0.00093808 0.002200224 -0.0003819888 6.73712e-05 0.0001447136"/>
            <geom name="hand" class="human" mesh="tawe_hand"/>
            <site name="hand_com" pos="-0.01538 0.01649 -0.02805"/>
            <!-- load-tetrahedron vertices (spec §4 frames 8-11) -->
            <site name="Handmpt1" pos="-0.1632993 -0.0666667 -0.0942809" size="0.003"/>
            <site name="Handmpt2" pos="0.1632993 -0.0666667 -0.0942809" size="0.003"/>
            <site name="Handmpt3" pos="0 -0.0666667 0.1885618" size="0.003"/>
            <site name="Handmpt4" pos="0 0.2 0" size="0.003"/>
          </body>
        </body>
      </body>

      <!-- ExoIMU1Frame (frame 12) = world -->
      <body name="exo_base">
        <geom name="exo_base" class="exo" mesh="tawe_exo_base"/>
        <site name="ExoIMU1" class="frame_site"/>
        <site name="ExoMed" class="frame_site" pos="-0.0686 0.012 0.0215"/>

        <!-- ExoPanFrame (frame 14): R_z(q_w1 - 0.3699) -->
        <body name="exo_pan" pos="-0.0686 0.012 0.0215" quat="0.9829454467 0 0 -0.1838973865">
          <joint name="w1" class="exo" axis="0 0 1"/>
          <inertial pos="-0.00308 -0.01054 -0.00187" mass="0.092"
                    fullinertia="2.08564e-05 1.68452e-05 2.27976e-05 -1.0258e-06 -2.86672e-07 -9.09052e-07"/>
          <geom name="exo_pan" class="exo" mesh="tawe_pan"/>
          <site name="pan_com" pos="-0.00308 -0.01054 -0.00187"/>

          <!-- ExoLink12Frame (frame 15): R_x(q_w2 + 0.7732) -->
          <body name="exo_link1" quat="0.926196352 0.3770415329 0 0">
            <joint name="w2" class="exo" axis="1 0 0"/>
            <inertial pos="0.02042 0.04805 0" mass="0.028"
                      fullinertia="4.172e-05 3.1192e-05 1.58816e-05 -5.4208e-06 -8.0332e-06 -1.89784e-05"/>
            <geom name="exo_link1" class="exo" mesh="tawe_link1"/>
            <site name="link1_com" pos="0.02042 0.04805 0"/>

            <!-- ExoLink23Frame (frame 16): R_x(q_w3 - 1.8355) -->
            <body name="exo_link2" pos="0 0.120 0" quat="0.6076087253 -0.794236512 0 0">
              <joint name="w3" class="exo" axis="1 0 0"/>
              <inertial pos="0.03456 0.060 0" mass="0.032"
                        fullinertia="6.9408e-05 5.952e-05 1.54016e-05 -4.8512e-06 1.06176e-05 2.60416e-05"/>
              <geom name="exo_link2" class="exo" mesh="tawe_link2"/>
              <site name="link2_com" pos="0.03456 0.060 0"/>

              <!-- ExoLink34Frame (frame 17): R_x(q_w4 + 0.7874) -->
              <body name="exo_link3" pos="0 0.120 0" quat="0.9234960349 0.3836079684 0 0">
                <joint name="w4" class="exo" axis="1 0 0"/>
                <inertial pos="0.00906 0.00828 0" mass="0.012"
                          fullinertia="6.8184e-07 1.956e-06 2.1312e-06 2.4132e-07 1.16988e-10 -2.8272e-11"/>
                <geom name="exo_link3" class="exo" mesh="tawe_link3"/>
                <site name="link3_com" pos="0.00906 0.00828 0"/>

                <!-- ExoLink45Frame (frame 18): R_y(q_w5 + 0.1527) -->
                <body name="exo_link4" pos="0 0.030 0" quat="0.9970867543 0 0.07627584349 0">
                  <joint name="w5" class="exo" axis="0 1 0"/>
                  <inertial pos="0.00172 -0.00449 -0.01065" mass="0.018"
                            fullinertia="2.8836e-06 2.6874e-06 2.9808e-06 7.7436e-09 -7.3962e-07 -4.2858e-07"/>
                  <geom name="exo_link4" class="exo" mesh="tawe_link4"/>
                  <site name="link4_com" pos="0.00172 -0.00449 -0.01065"/>

                  <!-- ExoAttachFrame (frame 19): R_z(q_w6 + 0.3268) -->
                  <body name="exo_attach" pos="0.010 0 -0.025" quat="0.9866798963 0 0 0.1626738521">
                    <joint name="w6" class="exo" axis="0 0 1"/>
                    <inertial pos="-0.00132 -0.01835 -0.00232" mass="0.030"
                              fullinertia="6.78e-06 9.318e-06 1.5501e-05 4.617e-07 4.95e-14 -1.9278e-13"/>
                    <geom name="exo_attach" class="exo" mesh="tawe_attach"/>
                    <site name="attach_com" pos="-0.00132 -0.01835 -0.00232"/>
                    <!-- ExoIMU2Frame (frame 20): R_z(+10 deg) -->
                    <site name="ExoIMU2" pos="-0.005 -0.030 0.001" quat="0.9961946981 0 0 0.08715574275"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <weld name="hand_exo_closure" class="closure" site1="IMU2" site2="ExoIMU2"/>
    <joint name="wrist_rud_split" class="closure" joint1="wrist_rud2" joint2="wrist_rud1" polycoef="0 1 0 0 0"/>
    <joint name="wrist_fe_split" class="closure" joint1="wrist_fe2" joint2="wrist_fe1" polycoef="0 1 0 0 0"/>
  </equality>

  <tendon>
    <!-- Euler-angle-rate dampers (see the header): coefficients = rows of G, refreshed at run time -->
    <fixed name="rud_rate" damping="0.1">
      <joint joint="wrist_rud1" coef="1"/>
      <joint joint="wrist_fe1" coef="0"/>
      <joint joint="wrist_rud2" coef="1"/>
      <joint joint="wrist_fe2" coef="0"/>
    </fixed>
    <fixed name="fe_rate" damping="0.1">
      <joint joint="wrist_rud1" coef="0"/>
      <joint joint="wrist_fe1" coef="1"/>
      <joint joint="wrist_rud2" coef="0"/>
      <joint joint="wrist_fe2" coef="1"/>
    </fixed>
    <fixed name="sp_rate" damping="0.1">
      <joint joint="wrist_rud1" coef="0"/>
      <joint joint="wrist_fe1" coef="0"/>
      <joint joint="wrist_rud2" coef="0"/>
      <joint joint="wrist_fe2" coef="0"/>
    </fixed>
  </tendon>

  <actuator>
    <!-- human torques (spec §5.3 inputs 1-2) -->
    <motor name="human_rud" site="hand_frame" refsite="wrist_base" gear="0 0 0 0 0 1"/>
    <motor name="human_fe" site="hand_frame" gear="0 0 0 1 0 0"/>
    <!-- TAWE motors (inputs 3-4) -->
    <motor name="w1" joint="w1" gear="1"/>
    <motor name="w2" joint="w2" gear="1"/>
  </actuator>

  <sensor>
    <framequat name="IMU1_quat" objtype="site" objname="IMU1"/>
    <framepos name="IMU1_pos" objtype="site" objname="IMU1"/>
    <framequat name="IMU2_quat" objtype="site" objname="IMU2"/>
    <framepos name="IMU2_pos" objtype="site" objname="IMU2"/>
    <gyro name="IMU2_gyro" site="IMU2"/>
    <jointpos name="w1_pos" joint="w1"/>
    <jointpos name="w2_pos" joint="w2"/>
    <jointpos name="w3_pos" joint="w3"/>
    <jointpos name="w4_pos" joint="w4"/>
    <jointpos name="w5_pos" joint="w5"/>
    <jointpos name="w6_pos" joint="w6"/>
  </sensor>
</mujoco>
