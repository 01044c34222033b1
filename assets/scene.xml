<!-- heli_mj scene: the helicopter above a ship whose landing deck moves as thesis eq. 6.1.
     World frame: x north, y west, z up (NED is diag(1,-1,-1) of it). The deck is a heavy free
     body whose pose and velocity heli_mj prescribes every step (plus an m*a feed-forward), so
     that contacts see the deck's real velocity: a mocap deck would have zero velocity. Without
     that loop (e.g. loaded on its own in a viewer) nothing holds the deck up and it falls. -->
<mujoco model="heli_mj scene">
  <compiler angle="radian" autolimits="true"/>
  <!-- 1 ms: the skid contacts use solref 4 ms, and MuJoCo wants >= 2 steps per contact time
       constant. heli_mj.sim.scene.SceneConfig(timestep=...) overrides it explicitly. -->
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler"/>
  <size memory="8M"/>
  <visual>
    <global offwidth="1920" offheight="1088" azimuth="135" elevation="-20"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="300"/>
  </visual>
  <default>
    <!-- ship parts that are only drawn -->
    <default class="ship">
      <geom contype="0" conaffinity="0"/>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.9 0.95 1"
             width="256" height="256"/>
    <texture name="sea" type="2d" builtin="checker" rgb1="0.12 0.3 0.5" rgb2="0.1 0.27 0.46"
             width="64" height="64"/>
    <material name="sea" texture="sea" texrepeat="40 40" reflectance="0.1"/>
    <texture name="deck" type="2d" builtin="checker" rgb1="0.42 0.43 0.45" rgb2="0.38 0.39 0.41"
             width="64" height="64"/>
    <material name="deck" texture="deck" texrepeat="4 4"/>
    <!-- the pad's fiducial: AprilTag tag36h11 id 0 (OpenCV's aruco DICT_APRILTAG_36h11
         marker with a one-cell white border: 10 x 10 cells, 32 px a cell) -->
    <texture name="apriltag" type="2d" file="apriltag_36h11_0.png"/>
    <material name="apriltag" texture="apriltag" specular="0" shininess="0"/>
  </asset>

  <include file="helicopter.xml"/>

  <worldbody>
    <light name="sun" pos="0 0 40" dir="0.2 0.3 -1" directional="true" castshadow="true"
           diffuse="0.7 0.7 0.7"/>
    <geom name="sea" class="ship" type="plane" size="150 150 0.1" pos="0 0 -3.0" material="sea"/>

    <!-- deck body origin = the landing-pad point on the deck's top surface -->
    <body name="deck" pos="0 0 0" childclass="ship">
      <freejoint name="deck_root"/>
      <inertial pos="0 0 0" mass="20000" diaginertia="40000 40000 60000"/>
      <!-- the one collision geom of the ship: contype 1 / conaffinity 2 meets the skids,
           tail boom and tail rotor (contype 2 / conaffinity 1) -->
      <geom name="deck" type="box" size="2.5 2.5 0.05" pos="0 0 -0.05" material="deck"
            contype="1" conaffinity="2" friction="1.0 0.01 0.001" solref="0.004 1"
            solimp="0.95 0.99 0.001"/>
      <!-- the pad's paint, 0.5 mm a layer: yellow ring, green disc, the AprilTag on top
           (its printed face 1.5 mm above the pad point). The tag is 0.625 m across with its
           white border, so its black square (the size a detector is given) is 0.5 m; turned
           half a turn so that the tag's image axes (right, down) are the deck's (x forward,
           y starboard) -->
      <geom name="pad" type="cylinder" size="0.75 0.00025" pos="0 0 0.00025"
            rgba="0.95 0.75 0.1 1"/>
      <geom name="pad_inner" type="cylinder" size="0.6 0.0005" pos="0 0 0.0005"
            rgba="0.2 0.45 0.25 1"/>
      <geom name="pad_tag" type="box" size="0.3125 0.3125 0.00075" pos="0 0 0.00075"
            quat="0 0 0 1" material="apriltag"/>
      <geom name="deck_edge_n" type="box" size="0.03 2.5 0.06" pos="2.5 0 0.0"
            rgba="0.9 0.9 0.2 1"/>
      <geom name="deck_edge_s" type="box" size="0.03 2.5 0.06" pos="-2.5 0 0.0"
            rgba="0.9 0.9 0.2 1"/>
      <!-- hull: the deck sits at the stern of a grey ship -->
      <geom name="hull" type="box" size="9 2.7 1.4" pos="6.3 0 -1.5" rgba="0.45 0.47 0.5 1"/>
      <geom name="hull_bow" type="box" size="1.9 1.9 1.4" pos="15.3 0 -1.501" euler="0 0 0.785"
            rgba="0.45 0.47 0.5 1"/>
      <geom name="hangar" type="box" size="1.6 2.2 1.2" pos="4.2 0 1.1"
            rgba="0.75 0.77 0.8 1"/>
      <geom name="bridge" type="box" size="1.5 1.8 1.6" pos="9.0 0 1.5"
            rgba="0.8 0.82 0.85 1"/>
      <geom name="waterline" type="box" size="9.05 2.75 0.12" pos="6.3 0 -2.6"
            rgba="0.6 0.1 0.1 1"/>
    </body>
  </worldbody>

  <!-- What the touchdown judge reads at every physics step, computed in C (rollout returns
       them per substep; each describes the state before its step):
       contact: per helicopter collision geom against the deck, up to 6 contacts of
         (found, normal force, two friction forces) in the contact frame
       framepos: skid corners and footprint centre in the deck frame (z = height above the
         deck plane along its normal, x y = position along the deck)
       framequat: the helicopter's attitude relative to the deck
       framepos of the tail points: with the corners, a bound on every collision geom's
         clearance, so that ticks far from the deck need no step-by-step sensors -->
  <sensor>
    <contact name="contact_skid_left" geom1="skid_left" geom2="deck" data="found force" num="6"/>
    <contact name="contact_skid_right" geom1="skid_right" geom2="deck" data="found force"
             num="6"/>
    <contact name="contact_tail_boom" geom1="tail_boom" geom2="deck" data="found force" num="6"/>
    <contact name="contact_tail_rotor_disc" geom1="tail_rotor_disc" geom2="deck"
             data="found force" num="6"/>
    <framepos name="deck_skid_corner_fl" objtype="site" objname="skid_corner_fl"
              reftype="body" refname="deck"/>
    <framepos name="deck_skid_corner_fr" objtype="site" objname="skid_corner_fr"
              reftype="body" refname="deck"/>
    <framepos name="deck_skid_corner_rl" objtype="site" objname="skid_corner_rl"
              reftype="body" refname="deck"/>
    <framepos name="deck_skid_corner_rr" objtype="site" objname="skid_corner_rr"
              reftype="body" refname="deck"/>
    <framepos name="deck_footprint" objtype="site" objname="footprint" reftype="body"
              refname="deck"/>
    <framequat name="deck_heli_quat" objtype="body" objname="heli" reftype="body"
               refname="deck"/>
    <framepos name="deck_tail_boom_root" objtype="site" objname="tail_boom_root"
              reftype="body" refname="deck"/>
    <framepos name="deck_tail_boom_tip" objtype="site" objname="tail_boom_tip"
              reftype="body" refname="deck"/>
    <framepos name="deck_tail_rotor_centre" objtype="site" objname="tail_rotor_centre"
              reftype="body" refname="deck"/>
  </sensor>

  <keyframe>
    <!-- hover: the exact trim of Table 2.1's parameters (eq. 4.41-4.43; phi0 = +2.733 deg,
         theta0 = 0.0147 deg) with the centre of gravity 8 m above the pad, deck level at the
         origin, everything at rest; ctrl is the rotor wrench of eq. 4.47 at the trim inputs
         (a0, b0, T_M0, T_T0) = (-0.000257 rad, 0.004745 rad, 80.351 N, 4.216 N) -->
    <key name="hover"
         qpos="0 0 8 0.999715659828 0.0238449793132 -0.000128242276826 3.05880417891e-06  0 0 0 1 0 0 0"
         ctrl="0.0206379983374 -0.381257390477 80.3505214405 0.247719886991 -0.00484992960929 3.83696237644 4.21644217191"/>
  </keyframe>
</mujoco>
