<?xml version="1.0" encoding="utf-8"?>
<!--
  DemPref Fetch Reach scene: a Fetch arm on a fixed base, driven through a mocap body welded to
  the gripper, with a table, an obstacle box and a goal pad.

  Written for this project from published numbers of the Fetch robot (link offsets, joint axes and
  ranges, masses and inertias as in gym's robotics Fetch model) and the DemPref scene facts. Collision
  shapes are primitives sized to the links' extents; the mobile base, wheels and head are fixed.
  Only shapes with closed-form collision functions are used (plane, capsule, box): MuJoCo 2.2 collides
  cylinders and ellipsoids with other shapes by an iterative convex method whose contacts jitter, and
  a cylindrical wrist made most finite-difference Jacobians of random rollouts inconsistent.

  Frames: the base sits where gym's FetchReach leaves it after reset (its slide joints at
  0.4049, 0.48, 0 added to the base offset 0.2869, 0.2641, 0), so world coordinates match gym's.

  Names the domain code needs: joints torso_lift_joint and the seven arm joints, body gripper_link,
  site grip, mocap body mocap, bodies table/obstacle/goal with one box geom each.
-->
<mujoco model="dempref_fetch_reach">
  <compiler angle="radian" autolimits="true"/>
  <!-- 0.5 ms physics step; the domain takes 20 of them per control step (10 ms). -->
  <option timestep="0.0005">
    <flag warmstart="enable"/>
  </option>

  <default>
    <default class="fetch">
      <joint armature="1" damping="50"/>
      <geom margin="0.001" solimp="0.99 0.99 0.01" solref="0.01 1" rgba="0.9 0.9 0.9 1"/>
      <default class="fetch_blue">
        <geom rgba="0.086 0.506 0.767 1"/>
      </default>
      <default class="fetch_grey">
        <geom rgba="0.356 0.361 0.376 1"/>
      </default>
      <default class="fetch_finger">
        <geom type="box" condim="4" friction="1 0.05 0.01" rgba="0.356 0.361 0.376 1"/>
      </default>
    </default>
    <default class="scene_box">
      <geom type="box" mass="2000"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 4" dir="0 0 -1" diffuse="0.8 0.8 0.8" ambient="0.2 0.2 0.2"/>
    <geom name="floor" type="plane" pos="0.8 0.75 0" size="0.85 0.7 1" rgba="0.2 0.2 0.2 1"/>

    <!-- Target of the gripper weld; placed by the controller every step. Draws only. -->
    <body name="mocap" mocap="true" pos="0 0 0">
      <geom type="box" size="0.005 0.005 0.005" contype="0" conaffinity="0" group="2" rgba="0 0.5 0 0.7"/>
    </body>

    <body name="base_link" childclass="fetch" pos="0.6918 0.7441 0">
      <inertial pos="-0.0036 0 0.0014" quat="0.7605 -0.0133 -0.0061 0.6491" mass="70.1294" diaginertia="1.2869 1.2236 0.9868"/>
      <geom name="base_link" class="fetch_grey" type="box" pos="0 0 0.18" size="0.286 0.264 0.18"/>

      <body name="torso_fixed_link" pos="-0.0869 0 0.3774">
        <inertial pos="-0.0722 0.0057 0.2656" quat="0.9995 0.0249 0.0177 0.011" mass="13.2775" diaginertia="0.3865 0.3394 0.1009"/>
        <geom name="torso_fixed_link" class="fetch_blue" type="box" pos="-0.1 0 0.212" size="0.068 0.155 0.231"/>
      </body>

      <body name="torso_lift_link" pos="-0.0869 0 0.3774">
        <inertial pos="-0.0013 -0.0009 0.2935" quat="0.9993 -0.0006 0.0336 0.0185" mass="10.7796" diaginertia="0.3365 0.3354 0.0943"/>
        <joint name="torso_lift_joint" type="slide" axis="0 0 1" range="0.0386 0.3861" damping="1e+07"/>
        <!-- The column only: the arm mount in front of it belongs to shoulder_pan_link. -->
        <geom name="torso_lift_link" type="box" pos="-0.06 0 0.32" size="0.11 0.16 0.28"/>

        <!-- Head pan and tilt are fixed at zero: they never touch the arm's kinematics. -->
        <body name="head_pan_link" pos="0.0531 0 0.603">
          <inertial pos="0.0321 0.0161 0.039" quat="0.5148 0.5451 -0.453 0.4823" mass="2.2556" diaginertia="0.0185 0.0128 0.0095"/>
          <geom name="head_pan_link" class="fetch_grey" type="box" pos="0.036 0 0.055" size="0.161 0.143 0.058"/>
          <body name="head_tilt_link" pos="0.1425 0 0.058">
            <inertial pos="0.0081 0.0025 0.0113" quat="0.6458 0.66 -0.274 0.2689" mass="0.9087" diaginertia="0.0063 0.0059 0.0014"/>
            <geom name="head_tilt_link" class="fetch_blue" type="box" size="0.055 0.105 0.055"/>
          </body>
        </body>

        <body name="shoulder_pan_link" pos="0.1195 0 0.3486">
          <inertial pos="0.0927 -0.0056 0.0564" quat="-0.1364 0.7624 -0.1562 0.613" mass="2.5587" diaginertia="0.009 0.0086 0.0041"/>
          <joint name="shoulder_pan_joint" axis="0 0 1" range="-1.6056 1.6056"/>
          <geom name="shoulder_pan_link" type="capsule" fromto="0 0 0 0.117 0 0.06" size="0.055"/>

          <body name="shoulder_lift_link" pos="0.117 0 0.06">
            <inertial pos="0.1432 0.0072 -0.0001" quat="0.4382 0.4382 0.555 0.555" mass="2.6615" diaginertia="0.0116 0.0112 0.0023"/>
            <joint name="shoulder_lift_joint" axis="0 1 0" range="-1.221 1.518"/>
            <geom name="shoulder_lift_link" class="fetch_blue" type="capsule" fromto="0 0 0 0.115 0 0" size="0.06"/>

            <body name="upperarm_roll_link" pos="0.219 0 0">
              <inertial pos="0.1165 0.0014 0" quat="-0.0136 0.707 0.0136 0.707" mass="2.3311" diaginertia="0.0047 0.0045 0.0019"/>
              <joint name="upperarm_roll_joint" axis="1 0 0" limited="false"/>
              <geom name="upperarm_roll_link" type="capsule" fromto="0 0 0 0.133 0 0" size="0.052"/>

              <body name="elbow_flex_link" pos="0.133 0 0">
                <inertial pos="0.1279 0.0073 0" quat="0.4332 0.4332 0.5589 0.5589" mass="2.1299" diaginertia="0.0086 0.0084 0.002"/>
                <joint name="elbow_flex_joint" axis="0 1 0" range="-2.251 2.251"/>
                <geom name="elbow_flex_link" class="fetch_blue" type="capsule" fromto="0 0 0 0.114 0 0" size="0.052"/>

                <body name="forearm_roll_link" pos="0.197 0 0">
                  <inertial pos="0.1097 -0.0266 0" quat="-0.0715 0.7035 0.0715 0.7035" mass="1.6563" diaginertia="0.0035 0.0031 0.0015"/>
                  <joint name="forearm_roll_joint" axis="1 0 0" limited="false" armature="2.7538" damping="3.5247" stiffness="10"/>
                  <geom name="forearm_roll_link" type="capsule" fromto="0.02 0 0 0.124 0 0" size="0.052"/>

                  <body name="wrist_flex_link" pos="0.1245 0 0">
                    <inertial pos="0.0882 0.0009 -0.0001" quat="0.4895 0.4895 0.5103 0.5103" mass="1.725" diaginertia="0.0042 0.0042 0.0018"/>
                    <joint name="wrist_flex_joint" axis="0 1 0" range="-2.16 2.16"/>
                    <geom name="wrist_flex_link" class="fetch_blue" type="capsule" fromto="0 0 0 0.064 0 0" size="0.052"/>

                    <body name="wrist_roll_link" pos="0.1385 0 0">
                      <inertial pos="0.0095 0.0004 -0.0002" mass="0.1354" diaginertia="0.0001 0.0001 0.0001"/>
                      <joint name="wrist_roll_joint" axis="1 0 0" limited="false"/>
                      <geom name="wrist_roll_link" type="box" pos="-0.0015 0 0" size="0.0215 0.052 0.052"/>

                      <body name="gripper_link" pos="0.1664 0 0">
                        <inertial pos="-0.09 -0.0001 -0.0017" quat="0 0.7071 0 0.7071" mass="1.5175" diaginertia="0.0024 0.0019 0.0013"/>
                        <geom name="gripper_link" type="box" pos="-0.093 0 0" size="0.061 0.063 0.04"/>
                        <site name="grip" pos="0.02 0 0" size="0.02" rgba="0 0 0 0"/>
                        <!-- Fingers are closed and not actuated (gym's FetchReach blocks them). -->
                        <body name="r_gripper_finger_link" pos="0 0.0159 0">
                          <inertial pos="-0.01 0 0" mass="4" diaginertia="0.1 0.1 0.1"/>
                          <geom name="r_gripper_finger_link" class="fetch_finger" pos="0 -0.008 0" size="0.0385 0.007 0.0135"/>
                        </body>
                        <body name="l_gripper_finger_link" pos="0 -0.0159 0">
                          <inertial pos="-0.01 0 0" mass="4" diaginertia="0.1 0.1 0.1"/>
                          <geom name="l_gripper_finger_link" class="fetch_finger" pos="0 0.008 0" size="0.0385 0.007 0.0135"/>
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

    <!-- DemPref scene (training variant); the domain moves these for the test variant. -->
    <body name="table" pos="1.5 0.75 0.1">
      <geom name="table" class="scene_box" size="0.3 0.706 0.3" rgba="0.93 0.93 0.93 1"/>
    </body>
    <body name="obstacle" pos="1.55 0.9 0.53">
      <geom name="obstacle" class="scene_box" size="0.2 0.2 0.44" rgba="0.3 0.3 0.8 1"/>
    </body>
    <body name="goal" pos="1.4 0.5 0.4">
      <geom name="goal" class="scene_box" size="0.065 0.05 0.01" rgba="1 0 0 1"/>
    </body>
  </worldbody>

  <equality>
    <!-- relpose = identity: the mocap frame is where the gripper frame should be. -->
    <weld body1="mocap" body2="gripper_link" relpose="0 0 0 1 0 0 0" solimp="0.9 0.95 0.001" solref="0.02 1"/>
  </equality>

  <contact>
    <!-- The base is welded to the world, so MuJoCo's parent-child filter does not cover it. -->
    <exclude body1="torso_lift_link" body2="base_link"/>
    <exclude body1="torso_lift_link" body2="torso_fixed_link"/>
    <exclude body1="torso_lift_link" body2="shoulder_pan_link"/>
  </contact>
</mujoco>
