<!--
  Truck-mounted hydraulic loader crane (7 dof: 3 revolute + 4 prismatic) with an underactuated
  discharge unit (2 passive cardan joints + yaw rotator + hook latch) and a waste container with
  two hooking rings.  Every number is explained in models/README.md.

  Frames: world x = truck longitudinal axis, z up, crane column on the origin.  The container body
  frame sits at the centre of its bottom face, its local +x is the hook insertion direction.

  Collision: every geom has contype=conaffinity=0; the only contacts are the explicit <pair>s at the
  bottom (hooks/latch against rings and roof, container against ground).  This keeps MJX's contact
  count fixed and small.
-->
<mujoco model="loader_crane">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" iterations="8" ls_iterations="8" solver="Newton" cone="pyramidal"
          integrator="Euler">
    <flag eulerdamp="disable"/>
  </option>
  <size memory="1M"/>

  <default>
    <geom contype="0" conaffinity="0" condim="3" friction="0.8 0.005 0.0001" rgba="0.85 0.55 0.1 1"/>
    <joint armature="0"/>
    <default class="ring">
      <geom type="capsule" size="0.02" rgba="0.2 0.2 0.2 1" mass="0"/>
    </default>
    <default class="hook">
      <geom type="capsule" rgba="0.15 0.15 0.6 1"/>
    </default>
    <default class="visual">
      <geom rgba="0.5 0.5 0.5 1" mass="0"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 20" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="30 30 0.1" rgba="0.35 0.4 0.35 1"/>
    <!-- truck: rigid, fixed, visual only (no vehicle dynamics) -->
    <geom name="truck_chassis" class="visual" type="box" pos="-2.5 0 0.8" size="4.0 1.25 0.4"/>
    <geom name="truck_cab" class="visual" type="box" pos="2.6 0 1.6" size="0.9 1.25 1.0"/>
    <geom name="crane_pedestal" class="visual" type="cylinder" pos="0 0 1.0" size="0.45 0.2"/>

    <!-- 1: slewing column, revolute about the vertical axis -->
    <body name="column" pos="0 0 1.2">
      <joint name="slew" type="hinge" axis="0 0 1" range="-2.9 2.9"/>
      <geom name="column_geom" type="capsule" fromto="0 0 0 0 0 1.8" size="0.25" mass="700"/>
      <!-- 2: main boom, revolute about the horizontal axis (+angle raises the boom) -->
      <body name="main_boom" pos="0 0 1.8">
        <joint name="main_boom" type="hinge" axis="0 -1 0" range="-0.35 1.40"/>
        <geom name="main_boom_geom" type="capsule" fromto="0 0 0 4.2 0 0" size="0.18" mass="650"/>
        <!-- 3: outer (knuckle) boom, revolute relative to the main boom -->
        <body name="outer_boom" pos="4.2 0 0">
          <joint name="outer_boom" type="hinge" axis="0 -1 0" range="-2.60 0.50"/>
          <geom name="outer_boom_geom" type="capsule" fromto="0 0 0 2.6 0 0" size="0.15" mass="450"/>
          <!-- 4..7: telescopic extensions, prismatic along the outer boom -->
          <body name="ext1" pos="0.8 0 0">
            <joint name="ext1" type="slide" axis="1 0 0" range="0 1.55"/>
            <geom name="ext1_geom" type="capsule" fromto="0 0 0 1.9 0 0" size="0.13" mass="200"/>
            <body name="ext2" pos="0.3 0 0">
              <joint name="ext2" type="slide" axis="1 0 0" range="0 1.55"/>
              <geom name="ext2_geom" type="capsule" fromto="0 0 0 1.7 0 0" size="0.115" mass="160"/>
              <body name="ext3" pos="0.3 0 0">
                <joint name="ext3" type="slide" axis="1 0 0" range="0 1.55"/>
                <geom name="ext3_geom" type="capsule" fromto="0 0 0 1.5 0 0" size="0.10" mass="130"/>
                <body name="ext4" pos="0.3 0 0">
                  <joint name="ext4" type="slide" axis="1 0 0" range="0 1.55"/>
                  <geom name="ext4_geom" type="capsule" fromto="0 0 0 1.45 0 0" size="0.09" mass="100"/>
                  <site name="tcp" pos="1.45 0 0" size="0.05" rgba="1 0 0 1"/>

                  <!-- discharge unit: passive cardan pair at the TCP (unactuated, light damping) -->
                  <body name="du_cardan" pos="1.45 0 0">
                    <joint name="swing_pitch" type="hinge" axis="0 1 0" damping="60" frictionloss="5"/>
                    <geom name="cardan_geom" type="sphere" size="0.08" mass="15" rgba="0.3 0.3 0.3 1"/>
                    <body name="du_hanger" pos="0 0 0">
                      <joint name="swing_roll" type="hinge" axis="1 0 0" damping="60" frictionloss="5"/>
                      <geom name="hanger_geom" type="capsule" fromto="0 0 -0.05 0 0 -1.2" size="0.07" mass="160"/>
                      <!-- actuated yaw rotator: turns the hook beam to the container's yaw -->
                      <body name="du_rotator" pos="0 0 -1.2">
                        <joint name="rotator" type="hinge" axis="0 0 1" damping="200" range="-3.1 3.1"/>
                        <geom name="beam_geom" type="box" pos="0 0 -0.06" size="0.10 0.58 0.06" mass="90"/>
                        <site name="du_com_ref" pos="0 0 -0.06" size="0.03"/>
                        <!-- two J-hooks at y=+-0.5: vertical shank, horizontal tip along +x, upturned nub -->
                        <geom name="hook_l_shank" class="hook" fromto="-0.08 0.5 -0.10 -0.08 0.5 -0.45" size="0.025" mass="12"/>
                        <geom name="hook_l_tip" class="hook" fromto="-0.08 0.5 -0.45 0.08 0.5 -0.45" size="0.02" mass="6"/>
                        <geom name="hook_l_nub" class="hook" fromto="0.08 0.5 -0.45 0.08 0.5 -0.415" size="0.015" mass="1"/>
                        <geom name="hook_r_shank" class="hook" fromto="-0.08 -0.5 -0.10 -0.08 -0.5 -0.45" size="0.025" mass="12"/>
                        <geom name="hook_r_tip" class="hook" fromto="-0.08 -0.5 -0.45 0.08 -0.5 -0.45" size="0.02" mass="6"/>
                        <geom name="hook_r_nub" class="hook" fromto="0.08 -0.5 -0.45 0.08 -0.5 -0.415" size="0.015" mass="1"/>
                        <site name="hook_point" pos="0 0 -0.45" size="0.02" rgba="0 1 0 1"/>
                        <!-- actuated latch: one arm per hook, closes the hook mouth above the nub -->
                        <body name="du_latch" pos="-0.08 0 -0.25">
                          <joint name="latch" type="hinge" axis="0 1 0" damping="20" range="-1.3 0.05"/>
                          <geom name="latch_l" class="hook" fromto="0 0.5 0 0.16 0.5 -0.14" size="0.012" mass="3"/>
                          <geom name="latch_r" class="hook" fromto="0 -0.5 0 0.16 -0.5 -0.14" size="0.012" mass="3"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- waste container: free body, frame at the centre of the bottom face -->
    <body name="container" pos="0 6 0">
      <freejoint name="container"/>
      <inertial pos="0 0 0.8" mass="400" diaginertia="193.3 193.3 170.7"/>
      <geom name="container_box" type="box" pos="0 0 0.9" size="0.8 0.8 0.9" rgba="0.1 0.45 0.2 1" mass="0"/>
      <!-- two hooking rings on the roof: a bar along y between two posts, bar centre 0.14 m above the roof -->
      <geom name="ring_l_bar" class="ring" fromto="0 0.42 1.94 0 0.58 1.94"/>
      <geom name="ring_l_post_a" class="ring" fromto="0 0.42 1.80 0 0.42 1.94"/>
      <geom name="ring_l_post_b" class="ring" fromto="0 0.58 1.80 0 0.58 1.94"/>
      <geom name="ring_r_bar" class="ring" fromto="0 -0.58 1.94 0 -0.42 1.94"/>
      <geom name="ring_r_post_a" class="ring" fromto="0 -0.58 1.80 0 -0.58 1.94"/>
      <geom name="ring_r_post_b" class="ring" fromto="0 -0.42 1.80 0 -0.42 1.94"/>
      <site name="container_bottom" pos="0 0 0" size="0.03"/>
    </body>
  </worldbody>

  <contact>
    <pair geom1="container_box" geom2="ground"/>
    <!-- left hook / left ring -->
    <pair geom1="hook_l_tip" geom2="ring_l_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_nub" geom2="ring_l_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_shank" geom2="ring_l_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="latch_l" geom2="ring_l_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_tip" geom2="ring_l_post_a" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_tip" geom2="ring_l_post_b" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_nub" geom2="ring_l_post_a" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_nub" geom2="ring_l_post_b" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_tip" geom2="container_box" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_l_nub" geom2="container_box" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <!-- right hook / right ring -->
    <pair geom1="hook_r_tip" geom2="ring_r_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_nub" geom2="ring_r_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_shank" geom2="ring_r_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="latch_r" geom2="ring_r_bar" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_tip" geom2="ring_r_post_a" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_tip" geom2="ring_r_post_b" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_nub" geom2="ring_r_post_a" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_nub" geom2="ring_r_post_b" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_tip" geom2="container_box" friction="0.3 0.3 0.005 0.0001 0.0001"/>
    <pair geom1="hook_r_nub" geom2="container_box" friction="0.3 0.3 0.005 0.0001 0.0001"/>
  </contact>

  <!-- torque/force actuators: the low-level PID of crane_mjx computes ctrl; ctrlrange = hydraulic limits -->
  <actuator>
    <motor name="slew" joint="slew" ctrlrange="-60000 60000"/>
    <motor name="main_boom" joint="main_boom" ctrlrange="-450000 450000"/>
    <motor name="outer_boom" joint="outer_boom" ctrlrange="-250000 250000"/>
    <motor name="ext1" joint="ext1" ctrlrange="-40000 40000"/>
    <motor name="ext2" joint="ext2" ctrlrange="-40000 40000"/>
    <motor name="ext3" joint="ext3" ctrlrange="-40000 40000"/>
    <motor name="ext4" joint="ext4" ctrlrange="-40000 40000"/>
    <motor name="rotator" joint="rotator" ctrlrange="-3000 3000"/>
    <motor name="latch" joint="latch" ctrlrange="-400 400"/>
  </actuator>
</mujoco>
