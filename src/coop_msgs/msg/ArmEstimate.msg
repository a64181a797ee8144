# One arm controller's estimate of the object, published for its peers every control step
# (the input of the synchronisation error e_s, Eq. 12). Computed from the arm's OWN joint
# states and its believed base only: x_hat_i = Y(q_i) theta_hat_Bi (Eq. 3).

std_msgs/Header header     # stamp: sim time of the joint state this estimate was computed from
string run_id              # RunInfo.run_id of the run this message belongs to
uint64 instance            # the publishing controller's instance id (EffortCommand.instance): a peer binds to one
uint8 arm                  # the publishing arm's id (1..N; its namespace is /arm<id>)
uint64 step                # control step k this estimate belongs to (stamp = k * control period)
float64[3] pose            # estimated object pose [x (m), y (m), R (rad)] in the plane frame (header.frame_id)
float64[3] pose_rate       # its time derivative, J_hat q_dot (Eq. 4) [m/s, m/s, rad/s]
float64[2] base_estimate   # current translational base estimate [B_x (m), B_y (m)]
uint8[] mac                # keyed MAC (coop_common.auth) over run id, instance, stamp, arm, step and the three arrays; empty without a run key
