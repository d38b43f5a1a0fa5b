<!--
  berth cooperative multibody reference: two servicers on one target, the paper's future work
  (cooperative missions; docs/models.md "Assembly", reference_data/README.md).

  Two free-floating servicers hold one free-floating target (500 kg, 1 m cube) in zero gravity,
  each through its own compliant 6-hinge arm and two-jaw gripper on its own grapple bar:

    servicer A (a_*): the bundled berthing.xml chaser, arm and gripper unchanged (1500 kg),
                      on the bar a_bar of the target's -y face;
    servicer B (b_*): a second servicer (1200 kg) on the far side, rotated 180 deg about z, with
                      a different arm (longer links, stiffer and more damped hinges, heavier
                      links), on the bar b_bar of the target's +y face.

  Each servicer's frame follows berthing.xml's conventions (docs/models.md): in its own axes x is
  the clamp normal, the gripper approaches its bar along +y; left jaw = clamp sx (on the -x side
  of the bar in the servicer's axes), right jaw = clamp dx. Servicer B's axes are A's turned
  by 180 deg about z, so B's sx pad presses on the bar face at world x = +0.02.

  The body poses written here ARE the grasp configuration: every arm joint at 0 = springref, and at
  jaw angle 0 each pad exactly touches its bar face. berthcli/multibody/coop.py closes the jaws of
  a grasp by theta0 = asin(P / (k L)) at its capture instant (lever L = 0.08 m) and leaves them at
  the touching angle with zero torque before it.

  Arm A (a_upper_arm -> a_forearm -> a_wrist -> a_gripper), as berthing.xml:
    links (0, 0.45, 0.45), (0, 0.45, -0.45); masses 0.4, 0.4, 0.4;
    shoulder_yaw (z), shoulder_pitch (x), elbow (x): 5e4 N m/rad, 200 N m s/rad;
    wrist_pitch (x), wrist_yaw (z), wrist_roll (y):  2e4 N m/rad,  60 N m s/rad.
  Arm B (b_upper_arm -> b_forearm -> b_wrist -> b_gripper):
    arm base 0.95 m from the servicer COM (a 1.8 m hull); links (0, 0.55, 0.40), (0, 0.50, -0.40);
    masses 0.5, 0.5, 0.45;
    shoulder_yaw, shoulder_pitch, elbow: 8e4 N m/rad, 300 N m s/rad;
    wrist_pitch, wrist_yaw, wrist_roll:  3e4 N m/rad,  90 N m s/rad.
  Both grippers (11.8 kg) and their jaws (0.5 kg each, hinge damping 0.05 N m s/rad) are the
  bundled hardware. ee_a = 14.0 kg, ee_b = 0.5 + 0.5 + 0.45 + 11.8 + 1.0 = 14.25 kg.

  Poses (world, servicer A's COM at the origin):
    target COM (0, 2.90, 0); a_grapple_point (0, 2.20, 0) = A's jaw line (A COM + 2.20 along +y);
    b_grapple_point (0, 3.60, 0) = B's jaw line = B COM (0, 5.85, 0) + 2.25 along B's +y
    (0.95 + 0.55 + 0.50 + 0.12 + 0.13).

  Contact: only the four explicit <pair>s below (pads on bars), no margin (measured with MuJoCo 4.2:
  a pair's margin shifts the spring's zero by the margin and its gap does not undo it, so a gap
  band cannot report open pads without changing the law). The gap of an open pad before capture
  comes from a distance sensor per pad instead. solref, solreffriction and friction written here
  are placeholders; coop.py overwrites them per scenario.
-->
<mujoco model="berth_cooperative">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <option timestep="1e-5" integrator="implicitfast" cone="elliptic" noslip_iterations="20"
          noslip_tolerance="1e-10" gravity="0 0 0" magnetic="0 0 0"/>

  <default>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.7 1"/>
    <site size="0.005" rgba="1 0 0 1"/>
  </default>

  <worldbody>
    <!-- ===================== servicer A: berthing.xml's chaser, arm, gripper ============== -->
    <body name="a_chaser" pos="0 0 0">
      <freejoint name="a_chaser_free"/>
      <inertial pos="0 0 0" mass="1500" diaginertia="1000 1000 1000"/>
      <geom name="a_hull" type="box" size="1 1 1" rgba="0.8 0.8 0.9 0.3"/>
      <body name="a_upper_arm" pos="0 1.05 0">
        <joint name="a_shoulder_yaw" type="hinge" axis="0 0 1" stiffness="5e4" damping="200" springref="0"/>
        <joint name="a_shoulder_pitch" type="hinge" axis="1 0 0" stiffness="5e4" damping="200" springref="0"/>
        <inertial pos="0 0.225 0.225" mass="0.4" diaginertia="0.0135 0.007 0.007"/>
        <geom name="a_upper_arm_link" type="capsule" fromto="0 0 0 0 0.45 0.45" size="0.03"/>
        <body name="a_forearm" pos="0 0.45 0.45">
          <joint name="a_elbow" type="hinge" axis="1 0 0" stiffness="5e4" damping="200" springref="0"/>
          <inertial pos="0 0.225 -0.225" mass="0.4" diaginertia="0.0135 0.007 0.007"/>
          <geom name="a_forearm_link" type="capsule" fromto="0 0 0 0 0.45 -0.45" size="0.025"/>
          <body name="a_wrist" pos="0 0.45 -0.45">
            <joint name="a_wrist_pitch" type="hinge" axis="1 0 0" stiffness="2e4" damping="60" springref="0"/>
            <joint name="a_wrist_yaw" type="hinge" axis="0 0 1" stiffness="2e4" damping="60" springref="0"/>
            <inertial pos="0 0.03 0" mass="0.4" diaginertia="0.002 0.002 0.002"/>
            <geom name="a_wrist_link" type="cylinder" fromto="0 0 0 0 0.06 0" size="0.04"/>
            <body name="a_gripper" pos="0 0.12 0">
              <joint name="a_wrist_roll" type="hinge" axis="0 1 0" pos="0 -0.12 0"
                     stiffness="2e4" damping="60" springref="0"/>
              <inertial pos="0 0 0" mass="11.8" diaginertia="0.045 0.030 0.045"/>
              <geom name="a_gripper_housing" type="box" size="0.07 0.05 0.07" rgba="0.3 0.3 0.35 1"/>
              <site name="a_jaw_line" pos="0 0.13 0"/>
              <body name="a_jaw_sx" pos="-0.02 0.05 0">
                <joint name="a_jaw_sx" type="hinge" axis="0 0 -1" damping="0.05"/>
                <inertial pos="0 0.04 0" mass="0.5" diaginertia="2.8333e-4 3.3333e-5 2.8333e-4"/>
                <geom name="a_jaw_sx_finger" type="box" pos="-0.017 0.04 0" size="0.007 0.04 0.01"/>
                <geom name="a_pad_sx" type="sphere" pos="-0.005 0.08 0" size="0.005"/>
              </body>
              <body name="a_jaw_dx" pos="0.02 0.05 0">
                <joint name="a_jaw_dx" type="hinge" axis="0 0 1" damping="0.05"/>
                <inertial pos="0 0.04 0" mass="0.5" diaginertia="2.8333e-4 3.3333e-5 2.8333e-4"/>
                <geom name="a_jaw_dx_finger" type="box" pos="0.017 0.04 0" size="0.007 0.04 0.01"/>
                <geom name="a_pad_dx" type="sphere" pos="0.005 0.08 0" size="0.005"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- ===================== target: two grapple bars ===================================== -->
    <body name="target" pos="0 2.90 0">
      <freejoint name="target_free"/>
      <inertial pos="0 0 0" mass="500" diaginertia="83.333 83.333 83.333"/>
      <geom name="target_hull" type="box" size="0.5 0.5 0.5" rgba="0.9 0.8 0.6 0.3"/>
      <!-- bar A on the -y face (y = -0.5 to -0.75), bar B on the +y face (y = +0.5 to +0.75);
           faces at x = -0.02 and +0.02 -->
      <geom name="a_bar" type="box" pos="0 -0.625 0" size="0.02 0.125 0.02"/>
      <geom name="b_bar" type="box" pos="0 0.625 0" size="0.02 0.125 0.02"/>
      <site name="a_grapple_point" pos="0 -0.70 0"/>
      <site name="b_grapple_point" pos="0 0.70 0"/>
    </body>

    <!-- ===================== servicer B: turned 180 deg about z, another arm =============== -->
    <body name="b_chaser" pos="0 5.85 0" quat="0 0 0 1">
      <freejoint name="b_chaser_free"/>
      <inertial pos="0 0 0" mass="1200" diaginertia="650 650 650"/>
      <geom name="b_hull" type="box" size="0.9 0.9 0.9" rgba="0.8 0.9 0.8 0.3"/>
      <body name="b_upper_arm" pos="0 0.95 0">
        <joint name="b_shoulder_yaw" type="hinge" axis="0 0 1" stiffness="8e4" damping="300" springref="0"/>
        <joint name="b_shoulder_pitch" type="hinge" axis="1 0 0" stiffness="8e4" damping="300" springref="0"/>
        <inertial pos="0 0.275 0.20" mass="0.5" diaginertia="0.0193 0.0067 0.0126"/>
        <geom name="b_upper_arm_link" type="capsule" fromto="0 0 0 0 0.55 0.40" size="0.03"/>
        <body name="b_forearm" pos="0 0.55 0.40">
          <joint name="b_elbow" type="hinge" axis="1 0 0" stiffness="8e4" damping="300" springref="0"/>
          <inertial pos="0 0.25 -0.20" mass="0.5" diaginertia="0.0171 0.0067 0.0104"/>
          <geom name="b_forearm_link" type="capsule" fromto="0 0 0 0 0.50 -0.40" size="0.025"/>
          <body name="b_wrist" pos="0 0.50 -0.40">
            <joint name="b_wrist_pitch" type="hinge" axis="1 0 0" stiffness="3e4" damping="90" springref="0"/>
            <joint name="b_wrist_yaw" type="hinge" axis="0 0 1" stiffness="3e4" damping="90" springref="0"/>
            <inertial pos="0 0.03 0" mass="0.45" diaginertia="0.0023 0.0023 0.0023"/>
            <geom name="b_wrist_link" type="cylinder" fromto="0 0 0 0 0.06 0" size="0.04"/>
            <body name="b_gripper" pos="0 0.12 0">
              <joint name="b_wrist_roll" type="hinge" axis="0 1 0" pos="0 -0.12 0"
                     stiffness="3e4" damping="90" springref="0"/>
              <inertial pos="0 0 0" mass="11.8" diaginertia="0.045 0.030 0.045"/>
              <geom name="b_gripper_housing" type="box" size="0.07 0.05 0.07" rgba="0.3 0.35 0.3 1"/>
              <site name="b_jaw_line" pos="0 0.13 0"/>
              <body name="b_jaw_sx" pos="-0.02 0.05 0">
                <joint name="b_jaw_sx" type="hinge" axis="0 0 -1" damping="0.05"/>
                <inertial pos="0 0.04 0" mass="0.5" diaginertia="2.8333e-4 3.3333e-5 2.8333e-4"/>
                <geom name="b_jaw_sx_finger" type="box" pos="-0.017 0.04 0" size="0.007 0.04 0.01"/>
                <geom name="b_pad_sx" type="sphere" pos="-0.005 0.08 0" size="0.005"/>
              </body>
              <body name="b_jaw_dx" pos="0.02 0.05 0">
                <joint name="b_jaw_dx" type="hinge" axis="0 0 1" damping="0.05"/>
                <inertial pos="0 0.04 0" mass="0.5" diaginertia="2.8333e-4 3.3333e-5 2.8333e-4"/>
                <geom name="b_jaw_dx_finger" type="box" pos="0.017 0.04 0" size="0.007 0.04 0.01"/>
                <geom name="b_pad_dx" type="sphere" pos="0.005 0.08 0" size="0.005"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <pair name="a_clamp_sx" geom1="a_pad_sx" geom2="a_bar" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
    <pair name="a_clamp_dx" geom1="a_pad_dx" geom2="a_bar" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
    <pair name="b_clamp_sx" geom1="b_pad_sx" geom2="b_bar" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
    <pair name="b_clamp_dx" geom1="b_pad_dx" geom2="b_bar" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
  </contact>

  <actuator>
    <!-- constant closing torque (N m) from each grasp's capture instant, 0 before it (coop.py) -->
    <motor name="a_jaw_sx_motor" joint="a_jaw_sx" gear="1"/>
    <motor name="a_jaw_dx_motor" joint="a_jaw_dx" gear="1"/>
    <motor name="b_jaw_sx_motor" joint="b_jaw_sx" gear="1"/>
    <motor name="b_jaw_dx_motor" joint="b_jaw_dx" gear="1"/>
  </actuator>

  <sensor>
    <!-- centres of mass, world axes; ee_* = the whole arm subtree's centre of mass -->
    <framepos name="servicer_a_pos" objtype="body" objname="a_chaser"/>
    <framelinvel name="servicer_a_vel" objtype="body" objname="a_chaser"/>
    <framepos name="servicer_b_pos" objtype="body" objname="b_chaser"/>
    <framelinvel name="servicer_b_vel" objtype="body" objname="b_chaser"/>
    <framepos name="target_pos" objtype="body" objname="target"/>
    <framelinvel name="target_vel" objtype="body" objname="target"/>
    <subtreecom name="ee_a_pos" body="a_upper_arm"/>
    <subtreelinvel name="ee_a_vel" body="a_upper_arm"/>
    <subtreecom name="ee_b_pos" body="b_upper_arm"/>
    <subtreelinvel name="ee_b_vel" body="b_upper_arm"/>
    <contact name="clamp_a_sx" geom1="a_pad_sx" geom2="a_bar" num="1"
             data="found force dist linvel angvel" reduce="mindist"/>
    <contact name="clamp_a_dx" geom1="a_pad_dx" geom2="a_bar" num="1"
             data="found force dist linvel angvel" reduce="mindist"/>
    <contact name="clamp_b_sx" geom1="b_pad_sx" geom2="b_bar" num="1"
             data="found force dist linvel angvel" reduce="mindist"/>
    <contact name="clamp_b_dx" geom1="b_pad_dx" geom2="b_bar" num="1"
             data="found force dist linvel angvel" reduce="mindist"/>
    <!-- signed pad-bar distance (m, < 0 in penetration), also when the pad is off its bar -->
    <distance name="gap_a_sx" geom1="a_pad_sx" geom2="a_bar" cutoff="0.01"/>
    <distance name="gap_a_dx" geom1="a_pad_dx" geom2="a_bar" cutoff="0.01"/>
    <distance name="gap_b_sx" geom1="b_pad_sx" geom2="b_bar" cutoff="0.01"/>
    <distance name="gap_b_dx" geom1="b_pad_dx" geom2="b_bar" cutoff="0.01"/>
  </sensor>
</mujoco>
