# Per-step internals of one arm controller, for recording and analysis.

std_msgs/Header header     # stamp: sim time of the joint state this step answered
string run_id              # RunInfo.run_id of the run this message belongs to
uint8 arm                  # arm id
uint8[] peers              # the arms whose estimates enter e_s: its neighbours in the communication graph (D7)
uint64 step                # control step k
uint64 peer_step           # step of the (oldest) peer estimate used for e_s at this step
string law                 # control law: annr | pid | erc
string variant             # law variant, e.g. working | literal (annr), paper (pid, erc)
float64[3] x_desired       # desired object pose x_d [m, m, rad]
float64[3] x_estimate      # this arm's estimated object pose x_hat_i [m, m, rad]
float64[3] e               # task-space error e = x_hat_i - x_d (Eq. 11) [m, m, rad]
float64[3] e_s             # synchronisation error e_si = x_hat_i - x_hat_peer (Eq. 12; N arms: the degree-
                           # normalised sum over the peers, docs/control.md D7) [m, m, rad]
float64[3] varsigma        # cross-coupling error (Eq. 13) [m, m, rad]; zeros for pid
float64[3] s               # joint-space sliding vector (Eq. 16) [rad/s]; zeros for pid
float64[3] effort          # the joint torque tau_i sent, within torque_limit [N m]
float64 nn_weight_norm     # Frobenius norm of the NN weights Theta_hat (Eq. 24); 0 for pid/erc
float64[2] base_estimate   # translational base estimate [B_x, B_y] (m)
float64 yaw_estimate       # base-yaw estimate (rad): the believed yaw unless it is adapted (docs/control.md D9)
float64 compute_time       # wall time spent in the control law this step (s)
uint64 clipped_commands    # commands so far whose law torque was beyond torque_limit (clipped before sending)
