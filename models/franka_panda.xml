<mujoco model="franka_panda">
  <!-- Simplified Franka Emika Panda, written from its published modified (Craig) DH
       parameters with primitive geoms only:
         a     = [0, 0, 0, 0.0825, -0.0825, 0, 0.088]
         d     = [0.333, 0, 0.316, 0, 0.384, 0, 0]
         alpha = [0, -pi/2, pi/2, pi/2, -pi/2, pi/2, pi/2], theta = 0, flange d = 0.107.
       Body i is DH frame i: pos = Tx(a_i) Rx(alpha_i) Tz(d_i), quat = Rx(alpha_i) relative to
       body i-1, hinge about the body z axis. The `ee` site is the flange frame (0.107 along
       the z axis of frame 7). Limits, velocity limits (custom numeric `velocity_limits`,
       rad/s) and torque limits (forcerange) from the Franka datasheet; masses about 18 kg.
       Arm geoms collide with the floor only (contype 1 / conaffinity 0; floor conaffinity 1). -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.1 0.15 0.2" width="128" height="128" mark="edge" markrgb="0.3 0.4 0.5"/>
    <material name="grid" texture="grid" texrepeat="8 8" texuniform="true" reflectance="0.1"/>
  </asset>
  <default>
    <joint type="hinge" axis="0 0 1" limited="true"/>
    <geom contype="1" conaffinity="0" condim="3"/>
    <site size="0.01"/>
  </default>
  <custom>
    <numeric name="velocity_limits" size="7" data="2.175 2.175 2.175 2.175 2.61 2.61 2.61"/>
    <text name="ftcontrol_task" data="pose"/>  <!-- the natural task (read by ftcontrol analyze) -->
  </custom>
  <worldbody>
    <light name="top" pos="0 0 3" dir="0 0 -1" directional="true"/>
    <light name="spot" pos="1.5 -1.5 2.5" dir="-1 1 -1" mode="targetbody" target="link0"/>
    <geom name="floor" type="plane" size="3 3 0.05" material="grid" contype="1" conaffinity="1"/>
    <body name="link0" pos="0 0 0">
      <inertial pos="-0.04 0 0.06" mass="2.9" diaginertia="0.012 0.013 0.009"/>
      <geom name="link0" type="cylinder" size="0.09 0.07" pos="0 0 0.07" rgba="0.92 0.92 0.92 1"/>
      <body name="link1" pos="0 0 0.333" quat="1 0 0 0">
        <joint name="j1" range="-2.8973 2.8973" armature="0.1" damping="0.5"/>
        <inertial pos="0 -0.01 -0.1" quat="0.707107 0 0.707107 -0" mass="2.7" diaginertia="0.00486 0.01081 0.01081"/>
        <geom name="link1" type="capsule" fromto="0 0 -0.193 0 0 0" size="0.06" rgba="0.95 0.95 0.95 1"/>
        <body name="link2" pos="0 0 0" quat="0.70710678118654757 -0.70710678118654746 0 0">
          <joint name="j2" range="-1.7628 1.7628" armature="0.1" damping="0.5"/>
          <inertial pos="0 -0.158 9.675e-18" quat="0.5 0.5 0.5 0.5" mass="2.7" diaginertia="0.00486 0.0249 0.0249"/>
          <geom name="link2_joint" type="cylinder" fromto="0 0 -0.06 0 0 0.06" size="0.06" rgba="0.25 0.25 0.27 1"/>
          <geom name="link2" type="capsule" fromto="0 0 0 0 -0.316 1.93494e-17" size="0.051" rgba="0.25 0.25 0.27 1"/>
          <body name="link3" pos="0 -0.316 1.93494e-17" quat="0.70710678118654757 0.70710678118654746 0 0">
            <joint name="j3" range="-2.8973 2.8973" armature="0.1" damping="0.5"/>
            <inertial pos="0.04125 0 0" quat="1 0 0 0" mass="2.4" diaginertia="0.00363 0.004235 0.004235"/>
            <geom name="link3_joint" type="cylinder" fromto="0 0 -0.055 0 0 0.055" size="0.055" rgba="0.95 0.95 0.95 1"/>
            <geom name="link3" type="capsule" fromto="0 0 0 0.0825 0 0" size="0.04675" rgba="0.95 0.95 0.95 1"/>
            <body name="link4" pos="0.0825 0 0" quat="0.70710678118654757 0.70710678118654746 0 0">
              <joint name="j4" range="-3.0718 -0.0698" armature="0.1" damping="0.5"/>
              <inertial pos="-0.04125 0.192 1.176e-17" quat="0.62847 1.92413e-17 -2.38143e-17 0.777834" mass="2.4" diaginertia="0.00363 0.03267 0.03267"/>
              <geom name="link4_joint" type="cylinder" fromto="0 0 -0.055 0 0 0.055" size="0.055" rgba="0.25 0.25 0.27 1"/>
              <geom name="link4" type="capsule" fromto="0 0 0 -0.0825 0.384 2.35132e-17" size="0.04675" rgba="0.25 0.25 0.27 1"/>
              <body name="link5" pos="-0.0825 0.384 2.35132e-17" quat="0.70710678118654757 -0.70710678118654746 0 0">
                <joint name="j5" range="-2.8973 2.8973" armature="0.05" damping="0.2"/>
                <inertial pos="0 0 0" quat="0.707107 0 0.707107 -0" mass="2.7" diaginertia="0.004084 0.004764 0.004764"/>
                <geom name="link5_joint" type="cylinder" fromto="0 0 -0.055 0 0 0.055" size="0.055" rgba="0.95 0.95 0.95 1"/>
                <body name="link6" pos="0 0 0" quat="0.70710678118654757 0.70710678118654746 0 0">
                  <joint name="j6" range="-0.0175 3.7525" armature="0.05" damping="0.2"/>
                  <inertial pos="0.044 0 0" quat="1 0 0 0" mass="1.5" diaginertia="0.001875 0.002188 0.002188"/>
                  <geom name="link6_joint" type="cylinder" fromto="0 0 -0.05 0 0 0.05" size="0.05" rgba="0.25 0.25 0.27 1"/>
                  <geom name="link6" type="capsule" fromto="0 0 0 0.088 0 0" size="0.0425" rgba="0.25 0.25 0.27 1"/>
                  <body name="link7" pos="0.088 0 0" quat="0.70710678118654757 0.70710678118654746 0 0">
                    <joint name="j7" range="-2.8973 2.8973" armature="0.05" damping="0.1"/>
                    <inertial pos="0 0 0.0535" quat="0.707107 0 0.707107 -0" mass="0.6" diaginertia="0.0006075 0.0008762 0.0008762"/>
                    <geom name="link7" type="cylinder" fromto="0 0 -0.02 0 0 0.107" size="0.045" rgba="0.95 0.95 0.95 1"/>
                    <site name="ee" pos="0 0 0.107" rgba="1 0 0 1"/>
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
    <position name="a1" joint="j1" kp="4000" kv="77.0" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-87 87"/>
    <position name="a2" joint="j2" kp="4000" kv="130.0" ctrllimited="true" ctrlrange="-1.7628 1.7628" forcelimited="true" forcerange="-87 87"/>
    <position name="a3" joint="j3" kp="3000" kv="94.2" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-87 87"/>
    <position name="a4" joint="j4" kp="3000" kv="90.6" ctrllimited="true" ctrlrange="-3.0718 -0.0698" forcelimited="true" forcerange="-87 87"/>
    <position name="a5" joint="j5" kp="600" kv="9.48" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-12 12"/>
    <position name="a6" joint="j6" kp="500" kv="8.93" ctrllimited="true" ctrlrange="-0.0175 3.7525" forcelimited="true" forcerange="-12 12"/>
    <position name="a7" joint="j7" kp="300" kv="6.23" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-12 12"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 -0.785 0 -2.356 0 1.571 0.785" ctrl="0 -0.785 0 -2.356 0 1.571 0.785"/>
  </keyframe>
</mujoco>
