<!--
  Differential-drive robot for wmrctl.mujoco_robot: a template for string.Template.
  Every $$name placeholder is filled in by wmrctl.mujoco_robot.MujocoRobot from MujocoParams (SI units).

  Frames: world z up.  The chassis body frame sits on the wheel axle, midway between the
  wheels, x forward, y to the left; a rest pose puts its origin at height $wheel_radius.
  Right wheel at y = -track/2, left wheel at y = +track/2; both hinges turn about +y, so a
  positive wheel speed rolls the robot forward (v_contact = v - omega * r = 0).
-->
<mujoco model="wmrctl_diffdrive">
  <compiler angle="radian" autolimits="true"/>

  <!-- implicitfast integrates the velocity servos' damping implicitly, so a stiff kv stays
       stable at a 1 ms step.  Elliptic friction cones with a large impratio make the
       tangential (friction) constraint much stiffer than the normal one: without it,
       MuJoCo's soft contacts let a rolling wheel creep sideways even far below mu*N. -->
  <option timestep="$timestep" integrator="implicitfast" cone="elliptic" impratio="$impratio"
          gravity="0 0 -9.81"/>

  <default>
    <!-- Robot geoms do not collide with each other (the wheels are children of the chassis,
         and the casters belong to it), only with the floor. -->
    <geom contype="1" conaffinity="0"/>
  </default>

  <worldbody>
    <!-- The floor has priority 1, so a wheel contact takes the floor's condim and friction:
         the configurable floor_friction is then the wheel/floor friction coefficient.
         Its solref time constant (default 5 ms, stiffer than MuJoCo's 20 ms) sets how far
         the soft contact lets a wheel sink: ~0.02 mm instead of ~0.25 mm, which would
         otherwise shrink the rolling radius by 0.5 %. -->
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="1"
          priority="1" condim="3" friction="$floor_friction 0.005 0.0001"
          solref="$contact_timeconst 1"/>

    <body name="chassis" pos="0 0 $wheel_radius">
      <freejoint name="root"/>
      <!-- Box chassis, centred slightly below the axle so its centre of mass hangs below
           the wheel hinges: the chassis then rests level on the two wheels (a stable
           pendulum about the axle) instead of leaning on a caster. -->
      <geom name="chassis" type="box" size="$chassis_half_length $chassis_half_width $chassis_half_height"
            pos="0 0 $chassis_z" mass="$chassis_mass" rgba="0.2 0.4 0.8 1"/>
      <!-- Two casters, front and back, a small gap above the floor at rest: they only
           carry load when the chassis pitches (hard acceleration), so the wheels carry
           the weight and traction does not depend on how soft contacts share a statically
           indeterminate load.  Priority 2 and condim 1 make them frictionless. -->
      <geom name="caster_front" type="sphere" size="$caster_radius" pos="$caster_x 0 $caster_z"
            mass="0.001" priority="2" condim="1" friction="0 0 0" rgba="0.7 0.7 0.7 1"/>
      <geom name="caster_back" type="sphere" size="$caster_radius" pos="-$caster_x 0 $caster_z"
            mass="0.001" priority="2" condim="1" friction="0 0 0" rgba="0.7 0.7 0.7 1"/>

      <!-- Each wheel is a cylinder (its mass and inertia, and its collision shape when
           wheel_contact = "cylinder": a flat tyre touching the floor along its width, at
           two rim points, which scrubs when the robot turns).  With wheel_contact =
           "sphere" (default) the floor is touched by a massless sphere of the wheel's
           radius instead: a crowned tyre with one contact point under the hinge, which
           rolls cleanly and turns without scrub.  The unused shape has contype 0. -->
      <body name="wheel_right" pos="0 -$half_track 0">
        <joint name="wheel_right" type="hinge" axis="0 1 0" damping="$wheel_damping"/>
        <geom name="wheel_right" type="cylinder" size="$wheel_radius $wheel_half_width"
              zaxis="0 1 0" mass="$wheel_mass" contype="$cylinder_contype" rgba="0.1 0.1 0.1 1"/>
        <geom name="tyre_right" type="sphere" size="$wheel_radius" mass="0"
              contype="$sphere_contype" group="3"/>
      </body>
      <body name="wheel_left" pos="0 $half_track 0">
        <joint name="wheel_left" type="hinge" axis="0 1 0" damping="$wheel_damping"/>
        <geom name="wheel_left" type="cylinder" size="$wheel_radius $wheel_half_width"
              zaxis="0 1 0" mass="$wheel_mass" contype="$cylinder_contype" rgba="0.1 0.1 0.1 1"/>
        <geom name="tyre_left" type="sphere" size="$wheel_radius" mass="0"
              contype="$sphere_contype" group="3"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Velocity servos: torque = kv * (omega_set - omega), clipped to +-torque_limit
         (forcerange), with the set point clipped to +-max_wheel_speed (ctrlrange).
         Order: right, left (matches MujocoRobot.wheel_speeds). -->
    <velocity name="wheel_right" joint="wheel_right" kv="$servo_gain"
              forcerange="-$torque_limit $torque_limit" ctrlrange="-$max_wheel_speed $max_wheel_speed"/>
    <velocity name="wheel_left" joint="wheel_left" kv="$servo_gain"
              forcerange="-$torque_limit $torque_limit" ctrlrange="-$max_wheel_speed $max_wheel_speed"/>
  </actuator>
</mujoco>
