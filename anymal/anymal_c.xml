<!--
  ANYmal C for ecim_ref, written from a parameter sheet
  (figures of ANYbotics' public description as packaged in MuJoCo Menagerie,
  and of legged_gym's ANYmal C task). Primitive geoms only; see README.md
  beside this file for where each figure came from and what was simplified.

  Frames: +x is the robot's heading, +y its left, +z up (base quat identity).
  Actuators: LF, RF, LH, RH x HAA, HFE, KFE, position (PD) control,
  stiffness 80 N m/rad, damping 2 N m s/rad, torque limit +-80 N m.
  No terrain here: ecim_ref/terrain.py adds the heightfield at run time.
-->
<mujoco model="anymal_c">
  <compiler angle="radian" autolimits="true"/>
  <!-- dt 0.005 s (x4 decimation = 50 Hz policy). Pyramidal cone with three
       no-slip iterations: the feet hold (no outward creep) at a moderate cost;
       see the contact table in anymal_c_parameters.md. implicitfast treats
       joint and actuator damping implicitly. -->
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal"
          noslip_iterations="3" iterations="20" ls_iterations="10"/>
  <size memory="2M"/>

  <default>
    <default class="anymal">
      <joint type="hinge" damping="1" frictionloss="0.1"/>
      <!-- robot geoms: contype 2 / conaffinity 1 collide with the terrain
           (contype 1 / conaffinity 2) and never with each other -->
      <geom contype="2" conaffinity="1" condim="3" friction="0.8 0.005 0.0001"
            density="0" group="1"/>
      <position kp="80" kv="2" forcerange="-80 80"/>
      <site group="3" rgba="1 0 0 0.2"/>
      <default class="foot">
        <geom type="sphere" size="0.03" friction="0.8 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.045" rgba="0.8 0.3 0.1 1"/>
      </default>
      <default class="shank">
        <geom type="capsule" size="0.03" rgba="0.6 0.6 0.6 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <body name="base" pos="0 0 0.62" childclass="anymal">
      <freejoint name="root"/>
      <inertial pos="0.0025 0 0.0502071" quat="0.5 0.5 0.5 0.5" mass="19.2035"
                diaginertia="0.639559 0.624031 0.217374"/>
      <geom name="base_box" type="box" size="0.29 0.07 0.09" rgba="0.9 0.55 0.1 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <site name="base_touch" type="box" size="0.30 0.08 0.10"/>

      <!-- ===== LF leg ===== -->
      <body name="LF_HIP" pos="0.2999 0.104 0" quat="0.258819 0.965926 0 0">
        <inertial pos="0.0566606 -0.015294 -0.00829784" quat="-0.127978 0.709783 -0.135278 0.679359"
                  mass="2.781" diaginertia="0.00585729 0.00491868 0.00329081"/>
        <joint name="LF_HAA" axis="1 0 0" range="-0.72 0.49"/>
        <body name="LF_THIGH" pos="0.0599 -0.0725816 -0.041905" quat="0.183013 -0.683013 0.683013 0.183013">
          <inertial pos="0.0308147 4.64995e-05 -0.245696" quat="0.993166 -0.00515309 -0.0806592 0.0841972"
                    mass="3.071" diaginertia="0.03025 0.0298943 0.00418465"/>
          <joint name="LF_HFE" axis="1 0 0"/>
          <geom name="LF_THIGH_geom" class="thigh" fromto="0.03 0 -0.07 0.09 0 -0.25"/>
          <site name="LF_THIGH_touch" type="capsule" fromto="0.03 0 -0.07 0.09 0 -0.25" size="0.055"/>
          <body name="LF_SHANK" pos="0.1003 0 -0.285">
            <inertial pos="0.005462 -0.0612528 -0.0806598" quat="0.992934 -0.115904 -0.00105487 -0.0254421"
                      mass="0.58842" diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="LF_KFE" axis="1 0 0"/>
            <geom name="LF_SHANK_geom" class="shank" fromto="0 -0.08795 -0.05 0.0115 -0.08795 -0.22"/>
            <site name="LF_SHANK_touch" type="capsule" fromto="0 -0.08795 -0.05 0.0115 -0.08795 -0.22" size="0.04"/>
            <geom name="LF_FOOT" class="foot" pos="0.01305 -0.08795 -0.31547"/>
            <site name="LF_FOOT_touch" type="sphere" pos="0.01305 -0.08795 -0.31547" size="0.04"/>
          </body>
        </body>
      </body>

      <!-- ===== RF leg ===== -->
      <body name="RF_HIP" pos="0.2999 -0.104 0" quat="0.258819 -0.965926 0 0">
        <inertial pos="0.0567633 0.015294 -0.00829784" quat="0.13524 0.679072 0.127985 0.710065"
                  mass="2.781" diaginertia="0.00585928 0.0049205 0.00329064"/>
        <joint name="RF_HAA" axis="1 0 0" range="-0.49 0.72"/>
        <body name="RF_THIGH" pos="0.0599 0.0725816 -0.041905" quat="0.183013 0.683013 0.683013 -0.183013">
          <inertial pos="0.0308147 4.64995e-05 -0.245696" quat="0.992775 -0.00512735 -0.0806685 0.0886811"
                    mass="3.071" diaginertia="0.0302511 0.0298933 0.0041845"/>
          <joint name="RF_HFE" axis="-1 0 0"/>
          <geom name="RF_THIGH_geom" class="thigh" fromto="0.03 0 -0.07 0.09 0 -0.25"/>
          <site name="RF_THIGH_touch" type="capsule" fromto="0.03 0 -0.07 0.09 0 -0.25" size="0.055"/>
          <body name="RF_SHANK" pos="0.1003 0 -0.285">
            <inertial pos="0.005462 0.0612528 -0.0806598" quat="0.992934 0.115904 -0.00105487 0.0254421"
                      mass="0.58842" diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="RF_KFE" axis="-1 0 0"/>
            <geom name="RF_SHANK_geom" class="shank" fromto="0 0.08795 -0.05 0.0115 0.08795 -0.22"/>
            <site name="RF_SHANK_touch" type="capsule" fromto="0 0.08795 -0.05 0.0115 0.08795 -0.22" size="0.04"/>
            <geom name="RF_FOOT" class="foot" pos="0.01305 0.08795 -0.31547"/>
            <site name="RF_FOOT_touch" type="sphere" pos="0.01305 0.08795 -0.31547" size="0.04"/>
          </body>
        </body>
      </body>

      <!-- ===== LH leg ===== -->
      <body name="LH_HIP" pos="-0.2999 0.104 0" quat="0 0 0.965926 -0.258819">
        <inertial pos="0.0567633 0.015294 -0.00829784" quat="0.13524 0.679072 0.127985 0.710065"
                  mass="2.781" diaginertia="0.00585928 0.0049205 0.00329064"/>
        <joint name="LH_HAA" axis="-1 0 0" range="-0.72 0.49"/>
        <body name="LH_THIGH" pos="0.0599 0.0725816 -0.041905" quat="0.183013 0.683013 0.683013 -0.183013">
          <inertial pos="0.0308147 4.64995e-05 -0.245696" quat="0.992775 -0.00512735 -0.0806685 0.0886811"
                    mass="3.071" diaginertia="0.0302511 0.0298933 0.0041845"/>
          <joint name="LH_HFE" axis="1 0 0"/>
          <geom name="LH_THIGH_geom" class="thigh" fromto="0.03 0 -0.07 0.09 0 -0.25"/>
          <site name="LH_THIGH_touch" type="capsule" fromto="0.03 0 -0.07 0.09 0 -0.25" size="0.055"/>
          <body name="LH_SHANK" pos="0.1003 0 -0.285">
            <inertial pos="0.005462 0.0612528 -0.0806598" quat="0.992934 0.115904 -0.00105487 0.0254421"
                      mass="0.58842" diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="LH_KFE" axis="1 0 0"/>
            <geom name="LH_SHANK_geom" class="shank" fromto="0 0.08795 -0.05 0.0115 0.08795 -0.22"/>
            <site name="LH_SHANK_touch" type="capsule" fromto="0 0.08795 -0.05 0.0115 0.08795 -0.22" size="0.04"/>
            <geom name="LH_FOOT" class="foot" pos="0.01305 0.08795 -0.31547"/>
            <site name="LH_FOOT_touch" type="sphere" pos="0.01305 0.08795 -0.31547" size="0.04"/>
          </body>
        </body>
      </body>

      <!-- ===== RH leg ===== -->
      <body name="RH_HIP" pos="-0.2999 -0.104 0" quat="0 0 -0.965926 -0.258819">
        <inertial pos="0.0566606 -0.015294 -0.00829784" quat="-0.127978 0.709783 -0.135278 0.679359"
                  mass="2.781" diaginertia="0.00585729 0.00491868 0.00329081"/>
        <joint name="RH_HAA" axis="-1 0 0" range="-0.49 0.72"/>
        <body name="RH_THIGH" pos="0.0599 -0.0725816 -0.041905" quat="-0.183013 0.683013 -0.683013 -0.183013">
          <inertial pos="0.0308147 4.64995e-05 -0.245696" quat="0.993166 -0.00515309 -0.0806592 0.0841972"
                    mass="3.071" diaginertia="0.03025 0.0298943 0.00418465"/>
          <joint name="RH_HFE" axis="-1 0 0"/>
          <geom name="RH_THIGH_geom" class="thigh" fromto="0.03 0 -0.07 0.09 0 -0.25"/>
          <site name="RH_THIGH_touch" type="capsule" fromto="0.03 0 -0.07 0.09 0 -0.25" size="0.055"/>
          <body name="RH_SHANK" pos="0.1003 0 -0.285">
            <inertial pos="0.005462 -0.0612528 -0.0806598" quat="0.992934 -0.115904 -0.00105487 -0.0254421"
                      mass="0.58842" diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="RH_KFE" axis="-1 0 0"/>
            <geom name="RH_SHANK_geom" class="shank" fromto="0 -0.08795 -0.05 0.0115 -0.08795 -0.22"/>
            <site name="RH_SHANK_touch" type="capsule" fromto="0 -0.08795 -0.05 0.0115 -0.08795 -0.22" size="0.04"/>
            <geom name="RH_FOOT" class="foot" pos="0.01305 -0.08795 -0.31547"/>
            <site name="RH_FOOT_touch" type="sphere" pos="0.01305 -0.08795 -0.31547" size="0.04"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="LF_HAA" joint="LF_HAA" class="anymal"/>
    <position name="LF_HFE" joint="LF_HFE" class="anymal"/>
    <position name="LF_KFE" joint="LF_KFE" class="anymal"/>
    <position name="RF_HAA" joint="RF_HAA" class="anymal"/>
    <position name="RF_HFE" joint="RF_HFE" class="anymal"/>
    <position name="RF_KFE" joint="RF_KFE" class="anymal"/>
    <position name="LH_HAA" joint="LH_HAA" class="anymal"/>
    <position name="LH_HFE" joint="LH_HFE" class="anymal"/>
    <position name="LH_KFE" joint="LH_KFE" class="anymal"/>
    <position name="RH_HAA" joint="RH_HAA" class="anymal"/>
    <position name="RH_HFE" joint="RH_HFE" class="anymal"/>
    <position name="RH_KFE" joint="RH_KFE" class="anymal"/>
  </actuator>

  <sensor>
    <framequat name="base_quat" objtype="site" objname="imu"/>
    <gyro name="base_gyro" site="imu"/>
    <accelerometer name="base_acc" site="imu"/>
    <velocimeter name="base_linvel" site="imu"/>
    <touch name="base_touch" site="base_touch"/>
    <touch name="LF_FOOT_touch" site="LF_FOOT_touch"/>
    <touch name="RF_FOOT_touch" site="RF_FOOT_touch"/>
    <touch name="LH_FOOT_touch" site="LH_FOOT_touch"/>
    <touch name="RH_FOOT_touch" site="RH_FOOT_touch"/>
    <touch name="LF_THIGH_touch" site="LF_THIGH_touch"/>
    <touch name="RF_THIGH_touch" site="RF_THIGH_touch"/>
    <touch name="LH_THIGH_touch" site="LH_THIGH_touch"/>
    <touch name="RH_THIGH_touch" site="RH_THIGH_touch"/>
    <touch name="LF_SHANK_touch" site="LF_SHANK_touch"/>
    <touch name="RF_SHANK_touch" site="RF_SHANK_touch"/>
    <touch name="LH_SHANK_touch" site="LH_SHANK_touch"/>
    <touch name="RH_SHANK_touch" site="RH_SHANK_touch"/>
  </sensor>

  <keyframe>
    <!-- legged_gym's ANYmal C default pose: HAA 0, HFE +-0.4, KFE -+0.8 -->
    <key name="stand" qpos="0 0 0.62 1 0 0 0  0 0.4 -0.8  0 0.4 -0.8  0 -0.4 0.8  0 -0.4 0.8"
         ctrl="0 0.4 -0.8  0 0.4 -0.8  0 -0.4 0.8  0 -0.4 0.8"/>
  </keyframe>
</mujoco>
