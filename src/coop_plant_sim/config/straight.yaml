# Paper scenario, straight line (Sec. 4.2): disc starts at (0, 0.6, 0) at rest.
/**:
  ros__parameters:
    mode: lockstep
    rate: 250.0
    duration: 15.0
    initial_pose: [0.0, 0.6, 0.0]
    arm1.base: [-0.4, 0.0]
    arm2.base: [0.4, 0.0]
    grasp_stiffness: 300000.0
    object_mass: 1.5
    object_inertia: 0.3
    object_radius: 0.2
