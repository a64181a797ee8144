# Layout of 3 arms (docs/physics.md "More than two arms"): the paper's arms 1 and 2, plus arm 3 above the disc.
# Use with a trajectory file:  sim --ros-args --params-file circle.yaml --params-file layout_3arms.yaml
# Every armK.* plant parameter can be set here (grasp_angle, base, elbow, grasp_stiffness, torque_limit, ...).
/**:
  ros__parameters:
    n_arms: 3
    arm3.base: [0.0, 2.0]          # true base (m); its controller believes [0.0, 2.01]
    arm3.grasp_angle: 1.5707963267948966     # rad: where it grasps the rim
    arm3.elbow: 1
