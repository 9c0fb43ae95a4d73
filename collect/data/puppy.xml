<!--
  Puppy, the quadruped of Hoffmann et al. (SAB 2012), for MuJoCo.

  Numbers from the lab's Webots model (see shared/reference/puppy-facts.md),
  restated Z-up, x forward, y left. Lengths in m, masses in kg, angles in rad.
  Legs in the order FL, FR, HL, HR. The ground and the arena are not in this
  file: collect.model adds them at load time from the ground catalog, so one
  robot file serves every ground.

  Joint sign conventions, as in the Webots model (whose servo axis is the
  robot's right, -y here, hence axis="0 -1 0"):
    hip  > 0 swings the leg forwards (the foot moves towards +x);
    knee > 0 bends the tibia so the foot moves forwards; the spring rests at
         +0.87 rad (the tibia is bent at rest, the foot ahead of the knee),
         and the knee sensor reads the angle from the straight leg.
-->
<mujoco model="puppy">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic">
    <!-- One small robot makes one constraint island: finding islands costs
         about a fifth of the step time and gains nothing here. -->
    <flag island="disable"/>
  </option>

  <custom>
    <!-- The hip servos as Webots drives them (Servo node, position mode):
         the commanded velocity is P x (target - angle), P = 10 /s (Webots'
         default controlP), capped at maxVelocity 6.54 rad/s, and the motor
         reaches it with at most maxForce 2.16 N m. PuPy sends a new target
         every 20 ms (its motor period, the sampling period). -->
    <numeric name="hip_controller_p" data="10"/>
    <numeric name="hip_max_speed_rad_s" data="6.54"/>
    <numeric name="hip_target_period_s" data="0.02"/>
    <!-- Height above the ground of the lowest foot when the robot is put
         down (start of a run, reset after a tumble). -->
    <numeric name="drop_clearance_m" data="0.005"/>
  </custom>

  <default>
    <!-- Robot geoms touch the ground and walls (conaffinity 1 there) but not
         each other: the real legs never collide. The ground's friction wins
         through its higher contact priority. -->
    <!-- Contact softness (every geom, so the ground and walls that
         collect.model adds inherit it): solref "0.004 1" (4 ms, critically
         damped), MuJoCo's default solimp; our choice, kept. The Webots
         world's contact (ERP 0.6, CFM 0.0001 at 2 ms) can be written in
         MuJoCo's direct form, solref "-150000 -500" and solimp d = 0.991,
         but with the compliant knees it never settles: on a plane the
         standing robot vibrates at 0.07 m/s in a 4-step cycle of its feet,
         and on the height field it is thrown (docs/gaits.md). ODE's
         friction pyramid is not modelled: under the lab's contact MuJoCo's
         pyramidal cone lets the feet sink 1.7 mm at mu 9 and 18 mm at mu 20.
         Webots' restitution (bounce 0.5 above 0.01 m/s) is not modelled
         either: a damping ratio of 0.2, which would give it for a linear
         spring, makes the 2 ms contacts unstable. -->
    <geom contype="1" conaffinity="0" friction="1 0.005 0.0001" solref="0.004 1" rgba="0.8 0.8 0.85 1"/>
    <default class="hip">
      <!-- No damping or position limits: the Webots Servo nodes have none
           (minPosition = maxPosition = 0 means no limits), and Webots'
           motors add no rotor inertia. The armature is collect.model's,
           derived there (below). -->
      <joint axis="0 -1 0"/>
      <!-- ODE drives a Webots servo as a velocity constraint: each step it
           applies the torque, at most maxForce 2.16 N m, that reaches
           V = P (target - angle), so under a static load the hip holds its
           target. As a MuJoCo actuator that is force = kv (V - velocity), a
           position actuator with kp = P kv (collect.model sets kp from
           hip_controller_p), whose velocity term implicitfast takes
           implicitly. A saturated actuator's step is explicit, though, and
           overshoots the commanded velocity unless the joint's inertia is
           at least h kv / 2, which collect.model gives each hip as its
           armature. So MuJoCo cannot have ODE's stiff motor (1 / CFM = 1e4
           N m s/rad, whose armature would be 10 kg m^2) nor a stiff servo
           without a large armature or a chattering hip:
           kv = 1 N m s/rad (armature 0.001 kg m^2, 8 times the free leg's
           inertia) is our choice, kept from the robot's earlier revisions;
           a static load L sags the hip by L / (kv P), 0.03 rad at 0.3 N m
           (docs/gaits.md measures stiffer servos). The cap of V at
           maxVelocity is not modelled (an actuator cannot clip a
           state-dependent command); tests/test_sim_joints.py measures how
           rarely it would bind in random-gait walking. -->
      <position kv="1" forcerange="-2.16 2.16"/>
    </default>
    <default class="knee">
      <!-- passive compliant knee (Webots: a Servo with maxForce 0): torsional
           spring 0.5 N m/rad and dampingConstant 0.001 N m s/rad, at rest at
           0.87 rad; no limits, as in the Webots model. Webots builds the
           spring as an ODE joint stop (ERP = hk / (hk + c), CFM = 1 /
           (hk + c)), a backward-Euler spring, which damps by c + h k;
           implicitfast takes damping implicitly but stiffness explicitly, so
           collect.model sets the joint's damping to c + h k (0.002 at 2 ms)
           and keeps c for the ODE cross-check. -->
      <joint axis="0 -1 0" stiffness="0.5" damping="0.001" springref="0.87"/>
    </default>
    <default class="femur">
      <!-- no contacts: the femur lies between trunk and tibia, which touch
           the ground before it in every pose; its collision tests cost time -->
      <geom type="box" size="0.006 0.002 0.025" pos="0 0 -0.025" mass="0.02" contype="0"/>
    </default>
    <default class="tibia">
      <geom type="box" size="0.0065 0.0085 0.04" pos="0 0 -0.01" mass="0.028"/>
    </default>
    <default class="foot">
      <!-- the foot cylinder lies across the leg (axis along y); its width
           gives each foot some resistance to rolling sideways -->
      <geom type="cylinder" size="0.01 0.0085" pos="0.003 0 -0.052" zaxis="0 1 0" mass="0.002"
            rgba="0.2 0.2 0.2 1"/>
      <!-- marks the foot (the pressure sensor is the foot geom's contact sensor) -->
      <site type="cylinder" size="0.013 0.011" pos="0.003 0 -0.052" zaxis="0 1 0" rgba="1 0 0 0.3"/>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.12">
      <freejoint name="root"/>
      <!-- trunk + battery: 0.56 kg, centre of mass offset as in Webots.
           Inertia as Webots computes it for a mass without an inertia
           matrix: the robot's bounding objects (trunk box, battery, four
           motor boxes 0.04 x 0.038 x 0.02 at x = +-0.08, y = +-0.022) at one
           density scaled to the mass, about their own centroid, the shape
           moved whole to the given centre of mass. -->
      <inertial pos="0.02 0 -0.01" mass="0.56" fullinertia="0.000402 0.002314 0.002449 0 -0.000147 0"/>
      <geom name="trunk" type="box" size="0.1 0.0375 0.02" mass="0"/>
      <geom name="battery" type="box" size="0.035 0.035 0.0125" pos="0.065 0 0.0325" mass="0"
            rgba="0.3 0.3 0.6 1"/>
      <body name="camera_mount" pos="0.09 0 0.07">
        <geom name="camera_mount" type="box" size="0.015 0.015 0.015" mass="0.04" rgba="0.2 0.2 0.2 1"/>
      </body>
      <!-- accelerometer (and the frame of the truth sensors): where the
           Webots model has it, at the centre of mass, axes of the trunk -->
      <site name="imu" pos="0.02 0 -0.01" size="0.005"/>

      <body name="femur_fl" pos="0.07 0.043 0">
        <joint name="hip_fl" class="hip"/>
        <geom name="femur_fl" class="femur"/>
        <body name="tibia_fl" pos="0 0 -0.05">
          <joint name="knee_fl" class="knee"/>
          <geom name="tibia_fl" class="tibia"/>
          <geom name="foot_fl" class="foot"/>
          <site name="foot_fl" class="foot"/>
        </body>
      </body>
      <body name="femur_fr" pos="0.07 -0.043 0">
        <joint name="hip_fr" class="hip"/>
        <geom name="femur_fr" class="femur"/>
        <body name="tibia_fr" pos="0 0 -0.05">
          <joint name="knee_fr" class="knee"/>
          <geom name="tibia_fr" class="tibia"/>
          <geom name="foot_fr" class="foot"/>
          <site name="foot_fr" class="foot"/>
        </body>
      </body>
      <body name="femur_hl" pos="-0.07 0.043 0">
        <joint name="hip_hl" class="hip"/>
        <geom name="femur_hl" class="femur"/>
        <body name="tibia_hl" pos="0 0 -0.05">
          <joint name="knee_hl" class="knee"/>
          <geom name="tibia_hl" class="tibia"/>
          <geom name="foot_hl" class="foot"/>
          <site name="foot_hl" class="foot"/>
        </body>
      </body>
      <body name="femur_hr" pos="-0.07 -0.043 0">
        <joint name="hip_hr" class="hip"/>
        <geom name="femur_hr" class="femur"/>
        <body name="tibia_hr" pos="0 0 -0.05">
          <joint name="knee_hr" class="knee"/>
          <geom name="tibia_hr" class="tibia"/>
          <geom name="foot_hr" class="foot"/>
          <site name="foot_hr" class="foot"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="hip_fl" joint="hip_fl" class="hip"/>
    <position name="hip_fr" joint="hip_fr" class="hip"/>
    <position name="hip_hl" joint="hip_hl" class="hip"/>
    <position name="hip_hr" joint="hip_hr" class="hip"/>
  </actuator>

  <!-- Sensor names are the channel names of puppy_data.schema; a sensor of
       dimension 3 gives <name>_x, _y, _z, and a quaternion <name>_w, _x, _y, _z. -->
  <sensor>
    <jointpos name="knee_fl" joint="knee_fl"/>
    <jointpos name="knee_fr" joint="knee_fr"/>
    <jointpos name="knee_hl" joint="knee_hl"/>
    <jointpos name="knee_hr" joint="knee_hr"/>
    <!-- Foot pressure as Webots' force TouchSensor reads it: the contact
         force on the foot projected on the sensor's axis, which the Webots
         model points along the tibia (the foot cylinder is turned 90 degrees
         about x inside the tibia's frame), clipped at 0 by its lookup table.
         collect.model projects the net contact force on each foot geom
         (vector sum, world frame) on its tibia's axis (the tibia body's z,
         from the foot towards the knee). Not a MuJoCo touch sensor: touch
         adds up the normal forces of every contact in its volume, and on the
         bumpy height field a foot wedged between prisms takes large opposing
         contact forces that cancel in the foot but add up in touch. -->
    <contact name="foot_fl" geom1="foot_fl" data="force" reduce="netforce"/>
    <contact name="foot_fr" geom1="foot_fr" data="force" reduce="netforce"/>
    <contact name="foot_hl" geom1="foot_hl" data="force" reduce="netforce"/>
    <contact name="foot_hr" geom1="foot_hr" data="force" reduce="netforce"/>
    <framezaxis name="tibia_axis_fl" objtype="body" objname="tibia_fl"/>
    <framezaxis name="tibia_axis_fr" objtype="body" objname="tibia_fr"/>
    <framezaxis name="tibia_axis_hl" objtype="body" objname="tibia_hl"/>
    <framezaxis name="tibia_axis_hr" objtype="body" objname="tibia_hr"/>
    <!-- The accelerometer (acc_x, _y, _z) is not a MuJoCo sensor here: Webots'
         (WbAccelerometer) reads the change of the sensor point's velocity
         since its previous reading, over the time between readings (PuPy
         reads every 20 ms), less gravity, in the sensor's axes; that is, the
         mean acceleration of the sample period, where MuJoCo's accelerometer
         gives the acceleration of one 2-ms step, which catches every foot
         strike's peak. collect.model computes Webots' reading from the
         velocity and orientation of the imu site below. -->
    <!-- ground truth -->
    <framepos name="pos" objtype="site" objname="imu"/>
    <framequat name="quat" objtype="site" objname="imu"/>
    <framelinvel name="vel" objtype="site" objname="imu"/>
    <jointpos name="hip_fl" joint="hip_fl"/>
    <jointpos name="hip_fr" joint="hip_fr"/>
    <jointpos name="hip_hl" joint="hip_hl"/>
    <jointpos name="hip_hr" joint="hip_hr"/>
  </sensor>
</mujoco>
