<mujoco model="kuka_iiwa14">
  <!-- Simplified KUKA LBR iiwa 14 R820, written from the published kinematic parameters
       (base-shoulder 0.36 m, shoulder-elbow 0.42 m, elbow-wrist 0.40 m, wrist-flange 0.126 m;
       joint axes z, y, z, -y, z, y, z from the base up) with primitive geoms only.
       At q = 0 the arm points straight up and every body frame is aligned with the world frame;
       the `ee` site is at the flange (z = 1.306 m), its z axis out of the flange.
       Axis signs, joint positions and the zero configuration agree with the MuJoCo Menagerie
       model kuka_iiwa_14/iiwa14.xml (its `attachment_site` coincides with `ee`).
       Joint limits +-170, 120, 170, 120, 170, 120, 175 deg; velocity limits 85, 85, 100, 75,
       130, 135, 135 deg/s (custom numeric `velocity_limits`, rad/s); torque limits (forcerange)
       320, 320, 176, 176, 110, 40, 40 Nm. Link masses approximate the real arm (about 30 kg).
       Arm geoms collide with the floor only (contype 1 / conaffinity 0; floor conaffinity 1). -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.15 0.2" width="128" height="128" mark="edge" markrgb="0.3 0.4 0.5"/>
    <material name="grid" texture="grid" texrepeat="8 8" texuniform="true" reflectance="0.1"/>
  </asset>
  <default>
    <joint type="hinge" limited="true"/>
    <geom contype="1" conaffinity="0" condim="3"/>
    <site size="0.01"/>
  </default>
  <custom>
    <numeric name="velocity_limits" size="7" data="1.48353 1.48353 1.745329 1.308997 2.268928 2.356194 2.356194"/>
    <text name="ftcontrol_task" data="pose"/>  <!-- the natural task (read by ftcontrol analyze) -->
  </custom>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <light name="spot" pos="1.5 -1.5 2.5" dir="-1 1 -1" mode="targetbody" target="link0"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="grid" contype="1" conaffinity="1"/>
    <body name="link0" pos="0 0 0">
      <inertial pos="-0.03 0 0.07" mass="6" diaginertia="0.04 0.045 0.035"/>
      <geom name="link0" type="cylinder" size="0.11 0.07875" pos="0 0 0.07875" rgba="0.3 0.3 0.32 1"/>
      <body name="link1" pos="0 0 0.1575">
        <joint name="j1" axis="0 0 1" range="-2.96706 2.96706" armature="0.1" damping="0.5"/>
        <inertial pos="0 0 0.11" mass="5.5" diaginertia="0.02992 0.02992 0.01547"/>
        <geom name="link1" type="capsule" fromto="0 0 0 0 0 0.2025" size="0.0675" rgba="0.75 0.75 0.78 1"/>
        <body name="link2" pos="0 0 0.2025">
          <joint name="j2" axis="0 1 0" range="-2.094395 2.094395" armature="0.1" damping="0.5"/>
          <inertial pos="0 0 0.1" mass="5.5" diaginertia="0.02607 0.02607 0.01547"/>
          <geom name="link2_joint" type="cylinder" fromto="0 -0.07875 0 0 0.07875 0" size="0.075" rgba="0.95 0.45 0.1 1"/>
          <geom name="link2" type="capsule" fromto="0 0 0 0 0 0.2045" size="0.0675" rgba="0.95 0.45 0.1 1"/>
          <body name="link3" pos="0 0 0.2045">
            <joint name="j3" axis="0 0 1" range="-2.96706 2.96706" armature="0.1" damping="0.3"/>
            <inertial pos="0 0 0.11" mass="3.5" diaginertia="0.01781 0.01781 0.007394"/>
            <geom name="link3" type="capsule" fromto="0 0 0 0 0 0.2155" size="0.0585" rgba="0.75 0.75 0.78 1"/>
            <body name="link4" pos="0 0 0.2155">
              <joint name="j4" axis="0 -1 0" range="-2.094395 2.094395" armature="0.1" damping="0.3"/>
              <inertial pos="0 0 0.09" mass="3.5" diaginertia="0.01315 0.01315 0.007394"/>
              <geom name="link4_joint" type="cylinder" fromto="0 -0.06825 0 0 0.06825 0" size="0.065" rgba="0.95 0.45 0.1 1"/>
              <geom name="link4" type="capsule" fromto="0 0 0 0 0 0.1845" size="0.0585" rgba="0.95 0.45 0.1 1"/>
              <body name="link5" pos="0 0 0.1845">
                <joint name="j5" axis="0 0 1" range="-2.96706 2.96706" armature="0.05" damping="0.2"/>
                <inertial pos="0 0 0.1" mass="3.0" diaginertia="0.0127 0.0127 0.0054"/>
                <geom name="link5" type="capsule" fromto="0 0 0 0 0 0.2155" size="0.054" rgba="0.75 0.75 0.78 1"/>
                <body name="link6" pos="0 0 0.2155">
                  <joint name="j6" axis="0 1 0" range="-2.094395 2.094395" armature="0.05" damping="0.1"/>
                  <inertial pos="0 0 0.03" mass="2.0" diaginertia="0.002112 0.002112 0.003025"/>
                  <geom name="link6_joint" type="cylinder" fromto="0 -0.05775 0 0 0.05775 0" size="0.055" rgba="0.95 0.45 0.1 1"/>
                  <geom name="link6" type="capsule" fromto="0 0 0 0 0 0.081" size="0.0495" rgba="0.95 0.45 0.1 1"/>
                  <body name="link7" pos="0 0 0.081">
                    <joint name="j7" axis="0 0 1" range="-3.054326 3.054326" armature="0.05" damping="0.1"/>
                    <inertial pos="0 0 0.02" mass="0.8" diaginertia="0.0005717 0.0005717 0.00081"/>
                    <geom name="link7" type="capsule" fromto="0 0 0 0 0 0.045" size="0.0405" rgba="0.75 0.75 0.78 1"/>
                    <site name="ee" pos="0 0 0.045" rgba="1 0 0 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="a1" joint="j1" kp="4000" kv="146.0" ctrllimited="true" ctrlrange="-2.96706 2.96706" forcelimited="true" forcerange="-320 320"/>
    <position name="a2" joint="j2" kp="4000" kv="176.0" ctrllimited="true" ctrlrange="-2.094395 2.094395" forcelimited="true" forcerange="-320 320"/>
    <position name="a3" joint="j3" kp="2000" kv="68.4" ctrllimited="true" ctrlrange="-2.96706 2.96706" forcelimited="true" forcerange="-176 176"/>
    <position name="a4" joint="j4" kp="2000" kv="68.2" ctrllimited="true" ctrlrange="-2.094395 2.094395" forcelimited="true" forcerange="-176 176"/>
    <position name="a5" joint="j5" kp="1000" kv="13.0" ctrllimited="true" ctrlrange="-2.96706 2.96706" forcelimited="true" forcerange="-110 110"/>
    <position name="a6" joint="j6" kp="500" kv="8.95" ctrllimited="true" ctrlrange="-2.094395 2.094395" forcelimited="true" forcerange="-40 40"/>
    <position name="a7" joint="j7" kp="300" kv="6.25" ctrllimited="true" ctrlrange="-3.054326 3.054326" forcelimited="true" forcerange="-40 40"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.5 0 -1.5 0 1.1 0" ctrl="0 0.5 0 -1.5 0 1.1 0"/>
  </keyframe>
</mujoco>
