<!-- heli_mj model helicopter (thesis Table 2.1), in the style of MuJoCo Menagerie.

     Body frame: MuJoCo FLU (x forward, y left, z up), origin at the centre of gravity. The
     thesis's FRD frame is diag(1, -1, -1) of this. Mass, inertia and the two rotor sites are
     set from HeliParams when heli_mj.sim.scene builds the scene; the values here are Table
     2.1's defaults, so this file also loads and flies on its own.

     Actuators: the rotor wrench of eq. 4.47 as seven unit-gear site motors (site frame = body
     FLU; MuJoCo applies the lever arms to the centre of gravity). Control ranges, wide enough
     that no run of heli_mj is clipped (largest |ctrl| measured: landings and campaigns 93 N,
     4.6 N m, 5.2 N; stable figure eights 141 N, 10.6 N m, 17 N; the diverging figure eights of
     the stability bisection, omega >= 0.836, 250 N, 216 N m, 280 N):
       main_force   +-250 N    every component of T_M (sin a cos b, ...), |T_M| <= 250 N, the
                               cascade's collective range (CascadeConfig.T_M_limits)
       main_moment  +-250 N m  reaction torque Q_M = C_M |T_M|^1.5 + D_M (sec. 2.2.2; 18.2 N m
                               at 250 N) plus the hinge torque K_beta (b, a); the controller
                               does not limit the flapping angles a, b
       tail_force   +-300 N    T_T, which the controller does not limit

     Landing gear: this file's skids are rigid (fixed to the fuselage, on a stiff contact).
     For the compliant gear (heli_mj.sim.gear_config.GearConfig, mode "compliant"),
     heli_mj.sim.scene moves each skid geom and its two corner sites onto its own body,
     "<skid>_gear", on a slide joint of the same name along body z (up = compression) with a
     spring-damper set from the static deflection, the damping ratio and the helicopter's
     mass, and adds the joints (at rest) to the keyframes. -->
<mujoco model="heli_mj helicopter">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="heli">
      <geom density="0"/>
      <motor ctrllimited="true"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="1"/>
      </default>
      <default class="collision">
        <!-- contype 2 / conaffinity 1: touches the deck (contype 1 / conaffinity 2) only -->
        <geom contype="2" conaffinity="1" group="3" friction="0.8 0.01 0.001" solref="0.004 1"
              solimp="0.95 0.99 0.001" condim="3" rgba="0.2 0.2 0.2 1"/>
      </default>
      <default class="main_force">
        <motor ctrlrange="-250 250"/>
      </default>
      <default class="main_moment">
        <motor ctrlrange="-250 250"/>
      </default>
      <default class="tail_force">
        <motor ctrlrange="-300 300"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="heli" pos="0 0 8" childclass="heli">
      <freejoint name="heli_root"/>
      <inertial pos="0 0 0" mass="8.2" diaginertia="0.18 0.34 0.28"/>

      <!-- visuals -->
      <geom name="fuselage" class="visual" type="ellipsoid" size="0.38 0.14 0.16"
            pos="0.05 0 0" rgba="0.85 0.15 0.1 1"/>
      <geom name="canopy" class="visual" type="ellipsoid" size="0.16 0.11 0.1"
            pos="0.24 0 0.06" rgba="0.2 0.3 0.45 0.9"/>
      <geom name="mast" class="visual" type="cylinder" size="0.02 0.05" pos="0 0 0.185"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="rotor_disc" class="visual" type="cylinder" size="0.9 0.004"
            pos="0 0 0.235" rgba="0.6 0.6 0.65 0.35"/>
      <geom name="blade_1" class="visual" type="box" size="0.9 0.03 0.006" pos="0 0 0.24"
            rgba="0.15 0.15 0.15 1"/>
      <geom name="tail_fin" class="visual" type="box" size="0.06 0.005 0.09"
            pos="-0.88 0 0.17" rgba="0.85 0.15 0.1 1"/>
      <geom name="strut_fl" class="visual" type="capsule" size="0.012"
            fromto="0.15 0.1 -0.1 0.17 0.22 -0.30" rgba="0.25 0.25 0.25 1"/>
      <geom name="strut_fr" class="visual" type="capsule" size="0.012"
            fromto="0.15 -0.1 -0.1 0.17 -0.22 -0.30" rgba="0.25 0.25 0.25 1"/>
      <geom name="strut_rl" class="visual" type="capsule" size="0.012"
            fromto="-0.15 0.1 -0.1 -0.17 0.22 -0.30" rgba="0.25 0.25 0.25 1"/>
      <geom name="strut_rr" class="visual" type="capsule" size="0.012"
            fromto="-0.15 -0.1 -0.1 -0.17 -0.22 -0.30" rgba="0.25 0.25 0.25 1"/>

      <!-- collision geoms: two skids, tail boom, tail rotor (tail strikes are detectable);
           boom and tail rotor are drawn too (group 1) -->
      <geom name="skid_left" class="collision" type="capsule" size="0.015"
            fromto="-0.35 0.22 -0.30 0.35 0.22 -0.30"/>
      <geom name="skid_right" class="collision" type="capsule" size="0.015"
            fromto="-0.35 -0.22 -0.30 0.35 -0.22 -0.30"/>
      <geom name="tail_boom" class="collision" type="capsule" size="0.03"
            fromto="-0.25 0 0.04 -0.88 0 0.08" rgba="0.85 0.15 0.1 1" group="1"/>
      <geom name="tail_rotor_disc" class="collision" type="cylinder" size="0.15 0.006"
            pos="-0.91 0.04 0.08" zaxis="0 1 0" rgba="0.6 0.6 0.65 0.5" group="1"/>

      <!-- rotor hubs at Table 2.1's positions (FRD (0, 0, -0.235) and (-0.91, 0, -0.08)) -->
      <site name="main_rotor" pos="0 0 0.235" size="0.02" rgba="1 1 0 1"/>
      <site name="tail_rotor" pos="-0.91 0 0.08" size="0.02" rgba="1 1 0 1"/>
      <!-- the downward fiducial camera (the vision sensor's default mount and intrinsics):
           15 cm below the centre of gravity (FRD (0, 0, 0.15)), looking down, the image's
           top towards the nose (MuJoCo camera x = body right, y = forward); 640 x 480 px,
           90 deg horizontal field of view: f = 320 px, vertical fovy = 2 atan(240 / 320) -->
      <camera name="down_camera" pos="0 0 -0.15" xyaxes="0 -1 0 1 0 0"
              fovy="73.7397952917" resolution="640 480"/>
      <!-- at the centre of gravity, for an IMU (gyro, accelerometer) -->
      <site name="imu" pos="0 0 0" size="0.01"/>
      <!-- skid bottoms (tube axis z -0.30 minus radius 0.015): the four corners and the
           footprint centre below the CG, read by the touchdown judge's sensors (scene.xml) -->
      <site name="skid_corner_fl" pos="0.35 0.22 -0.315" size="0.005"/>
      <site name="skid_corner_fr" pos="0.35 -0.22 -0.315" size="0.005"/>
      <site name="skid_corner_rl" pos="-0.35 0.22 -0.315" size="0.005"/>
      <site name="skid_corner_rr" pos="-0.35 -0.22 -0.315" size="0.005"/>
      <site name="footprint" pos="0 0 -0.315" size="0.005"/>
      <!-- the tail's collision geoms: boom axis ends and tail-rotor disc centre, for the
           judge's clearance bound (a capsule lies within its radius of its axis ends' segment,
           the disc within hypot(radius, half height) of its centre) -->
      <site name="tail_boom_root" pos="-0.25 0 0.04" size="0.005"/>
      <site name="tail_boom_tip" pos="-0.88 0 0.08" size="0.005"/>
      <site name="tail_rotor_centre" pos="-0.91 0.04 0.08" size="0.005"/>
    </body>
  </worldbody>

  <actuator>
    <!-- eq. 4.47, written in FRD and converted to this FLU site frame by heli_mj.sim.frames:
         main-rotor force T_M n and couple Q_M n + K_beta (b, a, 0) at the hub; the tail-rotor
         force -T_T j_B is +T_T along FLU y, so tail_fy's ctrl is T_T -->
    <motor name="main_fx" class="main_force" site="main_rotor" gear="1 0 0 0 0 0"/>
    <motor name="main_fy" class="main_force" site="main_rotor" gear="0 1 0 0 0 0"/>
    <motor name="main_fz" class="main_force" site="main_rotor" gear="0 0 1 0 0 0"/>
    <motor name="main_mx" class="main_moment" site="main_rotor" gear="0 0 0 1 0 0"/>
    <motor name="main_my" class="main_moment" site="main_rotor" gear="0 0 0 0 1 0"/>
    <motor name="main_mz" class="main_moment" site="main_rotor" gear="0 0 0 0 0 1"/>
    <motor name="tail_fy" class="tail_force" site="tail_rotor" gear="0 1 0 0 0 0"/>
  </actuator>
</mujoco>
