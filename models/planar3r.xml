<mujoco model="planar3r">
  <!-- Planar 3R arm of Roberts and Maciejewski (1996): 3 unit (1 m) links moving in the
       horizontal x-y plane at z = 0. All joint axes are along +z, so gravity (-z) does not
       load the joints. The base is at the origin; at q = 0 the links lie along +x and the
       `ee` site (tip of the last link) is at (3, 0, 0). There is no floor: nothing in the
       scene collides (all geoms have contype = conaffinity = 0). -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <default>
    <joint type="hinge" axis="0 0 1" limited="true" range="-2.9670597 2.9670597" armature="0.05" damping="0.1"/>
    <geom contype="0" conaffinity="0"/>
    <site size="0.03"/>
  </default>
  <custom>
    <numeric name="velocity_limits" size="3" data="2.0 2.0 2.0"/>
    <text name="ftcontrol_task" data="planar-xy"/>  <!-- the natural task (read by ftcontrol analyze) -->
  </custom>
  <worldbody>
    <light name="top" pos="1.5 0 5" dir="0 0 -1" directional="true"/>
    <geom name="base" type="cylinder" size="0.08 0.05" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0">
      <joint name="j1"/>
      <inertial pos="0.5 0 0" mass="1" diaginertia="0.0008 0.08373 0.08373"/>
      <geom name="link1" type="capsule" fromto="0 0 0 1 0 0" size="0.04" rgba="0.85 0.45 0.1 1"/>
      <body name="link2" pos="1 0 0">
        <joint name="j2"/>
        <inertial pos="0.5 0 0" mass="1" diaginertia="0.0008 0.08373 0.08373"/>
        <geom name="link2" type="capsule" fromto="0 0 0 1 0 0" size="0.04" rgba="0.2 0.5 0.8 1"/>
        <body name="link3" pos="1 0 0">
          <joint name="j3"/>
          <inertial pos="0.5 0 0" mass="1" diaginertia="0.0008 0.08373 0.08373"/>
          <geom name="link3" type="capsule" fromto="0 0 0 1 0 0" size="0.04" rgba="0.3 0.7 0.35 1"/>
          <site name="ee" pos="1 0 0" rgba="1 0 0 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="a1" joint="j1" kp="50000" kv="803.2" ctrllimited="true" ctrlrange="-2.9670597 2.9670597" forcelimited="true" forcerange="-1000 1000"/>
    <position name="a2" joint="j2" kp="30000" kv="363.7" ctrllimited="true" ctrlrange="-2.9670597 2.9670597" forcelimited="true" forcerange="-500 500"/>
    <position name="a3" joint="j3" kp="20000" kv="140.1" ctrllimited="true" ctrlrange="-2.9670597 2.9670597" forcelimited="true" forcerange="-250 250"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 1.570796 -1.570796" ctrl="0 1.570796 -1.570796"/>
  </keyframe>
</mujoco>
