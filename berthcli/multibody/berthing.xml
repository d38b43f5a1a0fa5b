<!--
  berth multibody reference model (reference_data/README.md; docs/models.md; notes/mujoco.md).

  A free-floating chaser (1500 kg) carries a compliant 6-joint arm whose gripper holds the grapple
  bar of a free-floating target (500 kg) between two hinged jaws, in zero gravity. The jaws are
  closed by constant-torque (motor) actuators, so they rotate freely and the two clamps' normal
  forces balance (paper Section 2).

  Conventions (docs/models.md): SI units; x is the clamp normal (the jaws squeeze along x), y and z are
  tangential; the gripper approaches the bar along +y. Left jaw = clamp sx (on the -x side of the
  bar), right jaw = clamp dx (+x side).

  The body poses written here ARE the grasp configuration: every arm joint is at 0 = springref, so
  the unloaded arm is at equilibrium, and at jaw angle 0 each pad exactly touches its bar face.
  berthcli/multibody/model.py closes each jaw by theta0 = asin(P / (k L)) (preload P = 150 N,
  lever L = 0.08 m from the hinge to the pad's contact point) and sets the hinge torque
  P L cos(theta0). Each hinge lies in the plane of its bar face, so turning a jaw moves its contact
  point along x only: the gripper can move along x relative to the bar without any tangential slip
  (a hinge off that plane makes the sphere pad roll and couples x to the gripper's yaw).

  Arm (chaser -> upper_arm -> forearm -> wrist -> gripper), hinge stiffness / damping:
    shoulder_yaw (z), shoulder_pitch (x), elbow (x): 5e4 N m/rad, 200 N m s/rad;
    wrist_pitch (x), wrist_yaw (z), wrist_roll (y):  2e4 N m/rad,  60 N m s/rad;
  springref 0 = the grasp pose. With the chaser held, the gripper's translational stiffness is
  about (4.6e4, 3.2e5, 4.6e4) N/m in x, y, z and the two lowest arm modes are 8.0 and 9.3 Hz with
  damping ratios 0.10 and 0.12. Jaw hinges: no stiffness, damping 0.05 N m s/rad.

  Numbers that an extended LPM reads from this file (docs/models.md), all plain values below:
    chaser:  body origin = centre of mass; mass 1500, diaginertia 1000 (2 m cube).
    target:  body origin = centre of mass; mass 500, diaginertia 83.333 (1 m cube);
             grapple point (site grapple_point) at (0, -0.70, 0) from the target COM.
    gripper: body origin = centre of mass; mass 11.8, diaginertia below;
             jaw line (site jaw_line, through both pad contacts) at (0, +0.13, 0) from its COM;
             wrist (site wrist, axis of joint wrist_roll) at (0, -0.12, 0) from its COM;
             the arm's centre of compliance (site arm_centre: the point, rigid with the gripper,
             where the arm's Cartesian stiffness couples translation and rotation least;
             berthcli/multibody/compliance.py computes it) at (0, -0.3908, 0.0900).
    arm + gripper + jaws (the LPM's 'ee') = 0.4 + 0.4 + 0.4 + 11.8 + 0.5 + 0.5 = 14.0 kg.

  Contact (the <contact> pairs): the solref, solreffriction and friction values written here are
  placeholders of the right form; model.py overwrites them per scenario (scaled direct solref
  (-k A, -c A), notes/mujoco.md) and records the compiled values in every trace's meta.
-->
<mujoco model="berth_berthing">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <!-- timestep, integrator, cone, noslip: notes/mujoco.md; noslip 20 sweeps to 1e-10 (measured:
       5 sweeps / tolerance 1e-6 leave a stick creep of ~1e-6 m/s). model.py sets timestep and
       noslip again from its settings. -->
  <option timestep="1e-5" integrator="implicitfast" cone="elliptic" noslip_iterations="20"
          noslip_tolerance="1e-10" gravity="0 0 0" magnetic="0 0 0"/>

  <default>
    <!-- no geom collides except through the explicit pairs below -->
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.7 1"/>
    <site size="0.005" rgba="1 0 0 1"/>
  </default>

  <worldbody>
    <!-- ===================== chaser (body 1) ===================== -->
    <body name="chaser" pos="0 0 0">
      <freejoint name="chaser_free"/>
      <inertial pos="0 0 0" mass="1500" diaginertia="1000 1000 1000"/>
      <geom name="chaser_hull" type="box" size="1 1 1" rgba="0.8 0.8 0.9 0.3"/>
      <site name="arm_base" pos="0 1.05 0"/>

      <!-- ============ compliant 6-joint arm (light links) ============ -->
      <!-- shoulder S = chaser + (0, 1.05, 0): yaw about z, pitch about x -->
      <body name="upper_arm" pos="0 1.05 0">
        <joint name="shoulder_yaw" type="hinge" axis="0 0 1" pos="0 0 0"
               stiffness="5e4" damping="200" springref="0"/>
        <joint name="shoulder_pitch" type="hinge" axis="1 0 0" pos="0 0 0"
               stiffness="5e4" damping="200" springref="0"/>
        <inertial pos="0 0.225 0.225" mass="0.4" diaginertia="0.0135 0.007 0.007"/>
        <geom name="upper_arm_link" type="capsule" fromto="0 0 0 0 0.45 0.45" size="0.03"/>

        <!-- elbow E = S + (0, 0.45, 0.45): pitch about x -->
        <body name="forearm" pos="0 0.45 0.45">
          <joint name="elbow" type="hinge" axis="1 0 0" pos="0 0 0"
                 stiffness="5e4" damping="200" springref="0"/>
          <inertial pos="0 0.225 -0.225" mass="0.4" diaginertia="0.0135 0.007 0.007"/>
          <geom name="forearm_link" type="capsule" fromto="0 0 0 0 0.45 -0.45" size="0.025"/>

          <!-- wrist W = E + (0, 0.45, -0.45) = chaser + (0, 1.95, 0): pitch about x, yaw about z -->
          <body name="wrist" pos="0 0.45 -0.45">
            <joint name="wrist_pitch" type="hinge" axis="1 0 0" pos="0 0 0"
                   stiffness="2e4" damping="60" springref="0"/>
            <joint name="wrist_yaw" type="hinge" axis="0 0 1" pos="0 0 0"
                   stiffness="2e4" damping="60" springref="0"/>
            <inertial pos="0 0.03 0" mass="0.4" diaginertia="0.002 0.002 0.002"/>
            <geom name="wrist_link" type="cylinder" fromto="0 0 0 0 0.06 0" size="0.04"/>

            <!-- ============ gripper: body origin = its centre of mass ============ -->
            <!-- gripper COM G = W + (0, 0.12, 0); roll about y at the wrist W -->
            <body name="gripper" pos="0 0.12 0">
              <joint name="wrist_roll" type="hinge" axis="0 1 0" pos="0 -0.12 0"
                     stiffness="2e4" damping="60" springref="0"/>
              <inertial pos="0 0 0" mass="11.8" diaginertia="0.045 0.030 0.045"/>
              <geom name="gripper_housing" type="box" size="0.07 0.05 0.07" rgba="0.3 0.3 0.35 1"/>
              <site name="wrist" pos="0 -0.12 0"/>
              <!-- the arm's centre of compliance at the grasp pose (multibody/compliance.py) -->
              <site name="arm_centre" pos="0 -0.3908 0.0900"/>
              <site name="jaw_line" pos="0 0.13 0"/>

              <!-- left jaw = clamp sx: hinge at (-0.02, 0.05, 0), in the plane of the bar face, so that
                   turning the jaw moves the pad's contact point along x only (no tangential slip) -->
              <body name="jaw_sx" pos="-0.02 0.05 0">
                <joint name="jaw_sx" type="hinge" axis="0 0 -1" pos="0 0 0" damping="0.05"/>
                <inertial pos="0 0.04 0" mass="0.5" diaginertia="2.8333e-4 3.3333e-5 2.8333e-4"/>
                <geom name="jaw_sx_finger" type="box" pos="-0.017 0.04 0" size="0.007 0.04 0.01"
                      rgba="0.2 0.4 0.8 1"/>
                <!-- pad: sphere of radius 0.005 whose contact point (0, 0.08, 0) lies at lever
                     L = 0.08 from the hinge, on the bar face x = -0.02 at jaw angle 0 -->
                <geom name="pad_sx" type="sphere" pos="-0.005 0.08 0" size="0.005" rgba="0.2 0.2 1 1"/>
              </body>

              <!-- right jaw = clamp dx: hinge at (+0.02, 0.05, 0), closes towards -x -->
              <body name="jaw_dx" pos="0.02 0.05 0">
                <joint name="jaw_dx" type="hinge" axis="0 0 1" pos="0 0 0" damping="0.05"/>
                <inertial pos="0 0.04 0" mass="0.5" diaginertia="2.8333e-4 3.3333e-5 2.8333e-4"/>
                <geom name="jaw_dx_finger" type="box" pos="0.017 0.04 0" size="0.007 0.04 0.01"
                      rgba="0.8 0.4 0.2 1"/>
                <geom name="pad_dx" type="sphere" pos="0.005 0.08 0" size="0.005" rgba="1 0.2 0.2 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- ===================== target (body 2): body origin = its centre of mass ============== -->
    <!-- grapple point = jaw line = chaser + (0, 2.20, 0); target COM 0.70 m beyond it along +y -->
    <body name="target" pos="0 2.90 0">
      <freejoint name="target_free"/>
      <inertial pos="0 0 0" mass="500" diaginertia="83.333 83.333 83.333"/>
      <geom name="target_hull" type="box" size="0.5 0.5 0.5" rgba="0.9 0.8 0.6 0.3"/>
      <!-- grapple bar: 0.04 x 0.25 x 0.04 m post from the target face (y = -0.5) to y = -0.75;
           its faces at x = -0.02 (clamp sx) and x = +0.02 (clamp dx) carry the contacts -->
      <geom name="grapple_bar" type="box" pos="0 -0.625 0" size="0.02 0.125 0.02"
            rgba="0.5 0.5 0.5 1"/>
      <site name="grapple_point" pos="0 -0.70 0"/>
    </body>
  </worldbody>

  <contact>
    <!-- Table 5 spring-damper per clamp with Coulomb friction mu = 0.3 (the paper's mu_d;
         MuJoCo has one coefficient) and torsional friction 0.004 m (a 2 cm pad, notes/mujoco.md).
         solref/solreffriction are overwritten by model.py. -->
    <pair name="clamp_sx" geom1="pad_sx" geom2="grapple_bar" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
    <pair name="clamp_dx" geom1="pad_dx" geom2="grapple_bar" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
  </contact>

  <actuator>
    <!-- constant closing torque (N m), ctrl set by model.py to P L cos(theta0) -->
    <motor name="jaw_sx_motor" joint="jaw_sx" gear="1"/>
    <motor name="jaw_dx_motor" joint="jaw_dx" gear="1"/>
  </actuator>

  <sensor>
    <!-- body = centre of mass (inertial frame), world axes -->
    <framepos name="chaser_pos" objtype="body" objname="chaser"/>
    <framelinvel name="chaser_vel" objtype="body" objname="chaser"/>
    <framepos name="target_pos" objtype="body" objname="target"/>
    <framelinvel name="target_vel" objtype="body" objname="target"/>
    <!-- ee = the whole 14 kg arm + gripper + jaws subtree -->
    <subtreecom name="ee_pos" body="upper_arm"/>
    <subtreelinvel name="ee_vel" body="upper_arm"/>
    <!-- per clamp, from mjData.contact / efc_force: found, force (contact frame, normal first),
         dist (< 0 in penetration), linvel and angvel of the bar relative to the pad (contact
         frame, normal first; linvel[0] > 0 separating, angvel[0] = spin about the normal) -->
    <contact name="clamp_sx" geom1="pad_sx" geom2="grapple_bar" num="1"
             data="found force dist linvel angvel" reduce="mindist"/>
    <contact name="clamp_dx" geom1="pad_dx" geom2="grapple_bar" num="1"
             data="found force dist linvel angvel" reduce="mindist"/>
  </sensor>
</mujoco>
