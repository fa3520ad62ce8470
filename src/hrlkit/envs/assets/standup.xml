<!--
  hrlkit/StandUp-v1: a planar three-link, two-joint robot after Morimoto & Doya (2001).
  Morimoto & Doya's physical parameters are not public. These are the links, masses, joints and
  torque limits of the feasibility study in the project's seeds README, with two changes (v1):
  * the foot is longer: heel -0.06 m, toe +0.16 m from the ankle (seeds: -0.04, +0.08). With the
    seeds' 12 cm foot a stand-up motion exists but is so fragile (a found controller stood from
    6/100 starts perturbed by +-1 deg, a found schedule from 32/100 at +-3 deg) that no learner
    found it; with this 22 cm foot a state-triggered controller stands from 95/100 starts
    perturbed by +-3 deg. It is still impossible quasi-statically: over all knee/hip angles
    with seat and heel down the COM stays >= 2.9 cm behind the heel (seeds' foot: 3.8 cm).
  * the shank capsule starts 15 mm above the ankle (seeds: at the ankle). At the ankle, its
    15 mm radius reached 3 mm below the 12 mm foot capsule, so the shank touched the floor
    whenever the foot was flat, which counts as a fall once lifted: only a robot tilted onto
    its toe could "stand".
  Every physical value of the env lives in this file; the Python env only overrides the torque
  limits and the reset pose.

  Zero joint angles = standing upright. Units: m, kg, s, rad (joint ranges in degrees).
  Sign convention: x is forward (towards the toe), z up. root_pitch (theta0) rotates the shank
  about +y, so a positive value leans the shank forward; knee and hip are positive in flexion
  (knee flexion swings the thigh backwards, hip flexion folds the trunk forwards).

  link   length  mass    COM from proximal joint  pitch inertia at COM  capsule radius
  shank  0.20    0.5     0.10                     0.002                 0.015
  thigh  0.20    0.8     0.10                     0.003                 0.020
  trunk  0.30    1.7     0.15                     0.014                 0.025
  Standing head height 0.012 + 0.70 = 0.712 m; total mass 3.0 kg.
-->
<mujoco model="standup">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <!-- Robot geoms collide only with the floor: contype 0 & conaffinity 1 against the
         floor's contype 1 & conaffinity 0. solref 0.005 stiffens the default (0.02) contact,
         which otherwise sinks millimetres and creeps. -->
    <geom contype="0" conaffinity="1" friction="0.8 0.005 0.0001" solref="0.005 1"
          rgba="0.7 0.5 0.3 1"/>
    <joint damping="0" armature="0"/>
    <default class="actuated">
      <joint type="hinge" damping="0.1" armature="0.01"/>
    </default>
  </default>

  <worldbody>
    <geom name="floor" type="plane" size="5 1 0.1" contype="1" conaffinity="0"
          rgba="0.8 0.8 0.8 1"/>
    <light pos="0 -2 3" dir="0 1 -1"/>

    <!-- The ankle point (shank bottom) sits at the foot capsule's axis, 0.012 m up. -->
    <body name="shank" pos="0 0 0.012">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.10" mass="0.5" diaginertia="0.002 0.002 0.002"/>
      <!-- The shank capsule starts above the foot capsule, so a flat foot is not shank contact. -->
      <geom name="shank" type="capsule" fromto="0 0 0.015 0 0 0.20" size="0.015"/>
      <!-- Foot: rigid on the shank, no ankle, not attached to the floor; heel -0.06, toe +0.16. -->
      <geom name="foot" type="capsule" fromto="-0.06 0 0 0.16 0 0" size="0.012"
            rgba="0.3 0.3 0.3 1"/>
      <site name="foot_centre" pos="0.05 0 0"/>

      <body name="thigh" pos="0 0 0.20">
        <joint name="knee" class="actuated" axis="0 -1 0" range="-3 145"/>
        <inertial pos="0 0 0.10" mass="0.8" diaginertia="0.003 0.003 0.003"/>
        <geom name="thigh" type="capsule" fromto="0 0 0 0 0 0.20" size="0.020"/>
        <!-- Seat: what the robot sits on, a sphere at the hip. -->
        <geom name="seat" type="sphere" pos="0 0 0.20" size="0.030" rgba="0.3 0.3 0.3 1"/>

        <body name="trunk" pos="0 0 0.20">
          <joint name="hip" class="actuated" axis="0 1 0" range="-3 170"/>
          <inertial pos="0 0 0.15" mass="1.7" diaginertia="0.014 0.014 0.014"/>
          <geom name="trunk" type="capsule" fromto="0 0 0 0 0 0.30" size="0.025"/>
          <site name="head" pos="0 0 0.30"/>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Action order (hip, knee) follows the paper's theta1 = hip, theta2 = knee.
       ctrlrange = torque limits in N m; the env may override them. -->
  <actuator>
    <motor name="hip" joint="hip" gear="1" ctrlrange="-6 6"/>
    <motor name="knee" joint="knee" gear="1" ctrlrange="-8 8"/>
  </actuator>
</mujoco>
