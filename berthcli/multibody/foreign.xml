<!--
  berth's second multibody reference model (reference_data/README.md, "The foreign model"): a
  stand-in for a user's MJCF, built to conventions other than berthing.xml's wherever the
  lumped model allows. It runs through berthcli/multibody/spec.py's FOREIGN description; nothing
  in the generator knows these names.

  Scene: a free-floating servicer (1750 kg) with a compliant 6-hinge arm whose hand holds a
  handrail on a free-floating client (620 kg) between two hinged fingers, zero gravity. Fixed by
  the lumped model (docs/models.md): SI units, x is the clamp normal, y and z tangential, the left
  finger (clamp sx) on the -x side of the rail. Otherwise different from berthing.xml:
  - the servicer sits on the +y side and the hand approaches along -y; the rail runs along z
    (parallel to the client's face), not along the approach;
  - no body origin is its centre of mass (every <inertial> has a pos);
  - arm axes y, z, z | x, y, z (shoulder roll, shoulder yaw, elbow yaw | wrist pitch, wrist roll,
    wrist yaw) with links of 0.67 m and 0.53 m off the approach axis, other stiffness, damping
    and masses; springref 0 at the written pose (the grasp pose, non-singular: the 6 x 6
    Jacobian at the hand has condition number 13);
  - fingers hinged BEHIND the rail face: each hinge lies 8 mm (one pad radius) outside its rail
    face, the sphere pad's centre on the hinge line (the line from the hinge along the finger),
    so the contact point C = pad centre + radius towards the rail is 8 mm off the hinge's
    plane along x: friction along y at a pad has a moment r_x F_y about the hinge;
  - each finger's centre of mass is off its hinge line; light hinge damping (0.02 N m s/rad);
  - no <sensor>: the generator adds the ones it reads.
  The jaws are closed by constant torques (motor actuators): berthcli/multibody/model.py solves the
  finger angle at which the pad carries the preload (100 N per clamp, spec.py) and sets the torque
  to the moment of that force about the hinge axis (about 100 N x 0.085 m = 8.5 N m).

  Masses: servicer 1750, client 620, arm + hand + fingers 0.9 + 0.7 + 0.45 + 9.6 + 2 x 0.32 =
  12.29 kg. Contact: the solref, solreffriction and friction below are placeholders of the right
  form; model.py sets them per scenario (scaled direct solref, notes/mujoco.md).
-->
<mujoco model="berth_foreign">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>

  <option timestep="1e-5" integrator="implicitfast" cone="elliptic" noslip_iterations="20"
          noslip_tolerance="1e-10" gravity="0 0 0" magnetic="0 0 0"/>

  <default>
    <geom contype="0" conaffinity="0" rgba="0.6 0.65 0.7 1"/>
    <site size="0.004" rgba="0 1 0 1"/>
  </default>

  <worldbody>
    <!-- ===================== servicer (chaser) ===================== -->
    <body name="servicer" pos="0 2.8 0">
      <freejoint name="servicer_free"/>
      <inertial pos="0 -0.02 0.02" mass="1750" diaginertia="1300 1150 1400"/>
      <geom name="servicer_bus" type="box" size="0.8 0.8 0.8" pos="0 0 0" rgba="0.8 0.9 0.8 0.3"/>

      <!-- shoulder S = servicer origin + (0.25, -0.87, -0.13): roll about y, yaw about z -->
      <body name="link_1" pos="0.25 -0.87 -0.13">
        <joint name="j1" type="hinge" axis="0 1 0" pos="0 0 0"
               stiffness="6e4" damping="180" springref="0"/>
        <joint name="j2" type="hinge" axis="0 0 1" pos="0 0 0"
               stiffness="4.5e4" damping="140" springref="0"/>
        <inertial pos="-0.175 -0.275 0.10" mass="0.9" diaginertia="0.028 0.012 0.034"/>
        <geom name="link_1_tube" type="capsule" fromto="0 0 0 -0.35 -0.55 0.20" size="0.035"/>

        <!-- elbow E = S + (-0.35, -0.55, 0.20): yaw about z -->
        <body name="link_2" pos="-0.35 -0.55 0.20">
          <joint name="j3" type="hinge" axis="0 0 1" pos="0 0 0"
                 stiffness="3.5e4" damping="110" springref="0"/>
          <inertial pos="0.05 -0.26 -0.025" mass="0.7" diaginertia="0.016 0.0012 0.016"/>
          <geom name="link_2_tube" type="capsule" fromto="0 0 0 0.10 -0.52 -0.05" size="0.028"/>

          <!-- wrist W = E + (0.10, -0.52, -0.05): pitch about x, roll about y -->
          <body name="link_3" pos="0.10 -0.52 -0.05">
            <joint name="j4" type="hinge" axis="1 0 0" pos="0 0 0"
                   stiffness="1.6e4" damping="45" springref="0"/>
            <joint name="j5" type="hinge" axis="0 1 0" pos="0 0 0"
                   stiffness="1.3e4" damping="40" springref="0"/>
            <inertial pos="0 -0.04 0" mass="0.45" diaginertia="0.0009 0.0006 0.0009"/>
            <geom name="link_3_body" type="cylinder" fromto="0 0 0 0 -0.08 0" size="0.035"/>

            <!-- ============ hand (the gripper): origin 0.16 m beyond the wrist ============ -->
            <body name="hand" pos="0 -0.16 0">
              <joint name="j6" type="hinge" axis="0 0 1" pos="0 0.16 0"
                     stiffness="1.1e4" damping="30" springref="0"/>
              <inertial pos="0.004 0.05 -0.006" mass="9.6" diaginertia="0.050 0.036 0.048"/>
              <geom name="hand_housing" type="box" pos="0 0.05 0" size="0.06 0.045 0.05"
                    rgba="0.35 0.3 0.3 1"/>
              <site name="wrist_point" pos="0 0.16 0"/>

              <!-- left finger = clamp sx, hinged 8 mm behind the rail face x = -0.022 -->
              <body name="finger_left" pos="-0.030 -0.035 0">
                <joint name="finger_left" type="hinge" axis="0 0 1" pos="0 0 0" damping="0.02"/>
                <inertial pos="-0.004 -0.045 0" mass="0.32" diaginertia="2.0e-4 1.45e-5 1.96e-4"/>
                <geom name="finger_left_body" type="box" pos="-0.006 -0.042 0"
                      size="0.006 0.042 0.01" rgba="0.2 0.5 0.3 1"/>
                <!-- pad centre on the hinge line, 0.085 m down the finger; contact point
                     (+0.008, -0.085, 0) from the hinge -->
                <geom name="tip_left" type="sphere" pos="0 -0.085 0" size="0.008"
                      rgba="0.1 0.8 0.3 1"/>
              </body>

              <!-- right finger = clamp dx, mirror image: closes towards -x -->
              <body name="finger_right" pos="0.030 -0.035 0">
                <joint name="finger_right" type="hinge" axis="0 0 -1" pos="0 0 0" damping="0.02"/>
                <inertial pos="0.004 -0.045 0" mass="0.32" diaginertia="2.0e-4 1.45e-5 1.96e-4"/>
                <geom name="finger_right_body" type="box" pos="0.006 -0.042 0"
                      size="0.006 0.042 0.01" rgba="0.5 0.2 0.3 1"/>
                <geom name="tip_right" type="sphere" pos="0 -0.085 0" size="0.008"
                      rgba="0.8 0.1 0.3 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- ===================== client (target) ===================== -->
    <body name="client" pos="0 -0.02 0">
      <freejoint name="client_free"/>
      <inertial pos="0.03 0 0.05" mass="620" diaginertia="74 66 81"/>
      <geom name="client_hull" type="box" pos="0.03 0 0.05" size="0.45 0.45 0.45"
            rgba="0.9 0.7 0.7 0.3"/>
      <!-- handrail along z, 0.15 m off the face y = +0.45, on two standoffs; its faces at
           x = -0.022 (clamp sx) and +0.022 (clamp dx) carry the contacts -->
      <geom name="handrail" type="box" pos="0 0.60 0.02" size="0.022 0.015 0.16"
            rgba="0.5 0.5 0.5 1"/>
      <geom name="standoff_low" type="cylinder" fromto="0 0.45 -0.12 0 0.585 -0.12" size="0.01"/>
      <geom name="standoff_high" type="cylinder" fromto="0 0.45 0.16 0 0.585 0.16" size="0.01"/>
      <site name="handrail_mid" pos="0 0.60 0.02"/>
    </body>
  </worldbody>

  <contact>
    <pair name="grip_left" geom1="tip_left" geom2="handrail" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
    <pair name="grip_right" geom1="tip_right" geom2="handrail" condim="4"
          friction="0.3 0.3 0.004 0 0" solref="-2.0e7 -1.2" solreffriction="-1 -10"
          solimp="1e-4 1e-4 0.001 0.5 2"/>
  </contact>

  <actuator>
    <motor name="drive_left" joint="finger_left" gear="1"/>
    <motor name="drive_right" joint="finger_right" gear="1"/>
  </actuator>
</mujoco>
