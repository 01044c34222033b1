<!-- heli_mj model helicopter (thesis Table 2.1). Body frame: MuJoCo FLU (x forward, y left,
     z up), origin at the centre of gravity. The thesis's FRD frame is diag(1,-1,-1) of this.
     Mass, inertia and rotor-site positions are overwritten from HeliParams when the scene is
     built (heli_mj.scene); the values here are Table 2.1's defaults. -->
<mujoco model="heli_mj helicopter">
  <default>
    <default class="heli_visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
    <default class="heli_collision">
      <!-- contype 2 / conaffinity 1: touches the deck (contype 1 / conaffinity 2) only -->
      <geom contype="2" conaffinity="1" group="3" density="0" friction="0.8 0.01 0.001"
            solref="0.004 1" solimp="0.95 0.99 0.001" condim="3" rgba="0.2 0.2 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <body name="heli" pos="0 0 8">
      <freejoint name="heli_root"/>
      <inertial pos="0 0 0" mass="8.2" diaginertia="0.18 0.34 0.28"/>

      <!-- visuals -->
      <geom name="fuselage" class="heli_visual" type="ellipsoid" size="0.38 0.14 0.16"
            pos="0.05 0 0" rgba="0.85 0.15 0.1 1"/>
      <geom name="canopy" class="heli_visual" type="ellipsoid" size="0.16 0.11 0.1"
            pos="0.24 0 0.06" rgba="0.2 0.3 0.45 0.9"/>
      <geom name="mast" class="heli_visual" type="cylinder" size="0.02 0.05" pos="0 0 0.185"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="rotor_disc" class="heli_visual" type="cylinder" size="0.9 0.004"
            pos="0 0 0.235" rgba="0.6 0.6 0.65 0.35"/>
      <geom name="blade_1" class="heli_visual" type="box" size="0.9 0.03 0.006" pos="0 0 0.24"
            rgba="0.15 0.15 0.15 1"/>
      <geom name="tail_fin" class="heli_visual" type="box" size="0.06 0.005 0.09"
            pos="-0.88 0 0.17" rgba="0.85 0.15 0.1 1"/>
      <geom name="strut_fl" class="heli_visual" type="capsule" fromto="0.15 0.1 -0.1 0.17 0.22 -0.30" size="0.012" rgba="0.25 0.25 0.25 1"/>
      <geom name="strut_fr" class="heli_visual" type="capsule" fromto="0.15 -0.1 -0.1 0.17 -0.22 -0.30" size="0.012" rgba="0.25 0.25 0.25 1"/>
      <geom name="strut_rl" class="heli_visual" type="capsule" fromto="-0.15 0.1 -0.1 -0.17 0.22 -0.30" size="0.012" rgba="0.25 0.25 0.25 1"/>
      <geom name="strut_rr" class="heli_visual" type="capsule" fromto="-0.15 -0.1 -0.1 -0.17 -0.22 -0.30" size="0.012" rgba="0.25 0.25 0.25 1"/>

      <!-- collision geoms: two skids, tail boom, tail rotor (tail strikes are detectable) -->
      <geom name="skid_left" class="heli_collision" type="capsule" size="0.015"
            fromto="-0.35 0.22 -0.30 0.35 0.22 -0.30"/>
      <geom name="skid_right" class="heli_collision" type="capsule" size="0.015"
            fromto="-0.35 -0.22 -0.30 0.35 -0.22 -0.30"/>
      <geom name="tail_boom" class="heli_collision" type="capsule" size="0.03"
            fromto="-0.25 0 0.04 -0.88 0 0.08" rgba="0.85 0.15 0.1 1" group="1"/>
      <geom name="tail_rotor_disc" class="heli_collision" type="cylinder" size="0.15 0.006"
            pos="-0.91 0.04 0.08" zaxis="0 1 0" rgba="0.6 0.6 0.65 0.5" group="1"/>

      <!-- rotor hubs at the thesis's positions (FRD (0,0,-0.235) and (-0.91,0,-0.08)) -->
      <site name="main_rotor" pos="0 0 0.235" size="0.02" rgba="1 1 0 1"/>
      <site name="tail_rotor" pos="-0.91 0 0.08" size="0.02" rgba="1 1 0 1"/>
      <site name="cg" pos="0 0 0" size="0.01"/>
    </body>
  </worldbody>

  <actuator>
    <!-- the rotor wrench of eq. 4.47, in the site frame (FLU); MuJoCo applies the lever arms -->
    <motor name="main_fx" site="main_rotor" gear="1 0 0 0 0 0"/>
    <motor name="main_fy" site="main_rotor" gear="0 1 0 0 0 0"/>
    <motor name="main_fz" site="main_rotor" gear="0 0 1 0 0 0"/>
    <motor name="main_mx" site="main_rotor" gear="0 0 0 1 0 0"/>
    <motor name="main_my" site="main_rotor" gear="0 0 0 0 1 0"/>
    <motor name="main_mz" site="main_rotor" gear="0 0 0 0 0 1"/>
    <motor name="tail_fy" site="tail_rotor" gear="0 1 0 0 0 0"/>
  </actuator>
</mujoco>
