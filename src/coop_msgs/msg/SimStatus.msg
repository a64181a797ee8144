# Plant simulator bookkeeping, published every step. Carries the ground truth that the
# controllers never see (true bases), so bags can score base-frame calibration.

std_msgs/Header header        # stamp: sim time of the state just published
string run_id              # RunInfo.run_id of the run this message belongs to
uint64 step                   # step k whose state was just published
string mode                   # lockstep | realtime
float64[] true_bases          # every arm's true base, [x_1, y_1, x_2, y_2, ..] in arm order (m)
float64[6] object_twist       # true object [x, y, R, x_dot, y_dot, R_dot] (m, rad, m/s, rad/s)
uint64[] rejected_commands     # per arm (arm order): commands rejected by validation so far
uint64[] late_commands         # per arm (realtime): commands that arrived after their deadline
uint64[] missing_commands      # per arm (realtime): steps integrated without a fresh command
uint64[] saturated_commands    # per arm (arm order): commands clipped by a drive torque or slew limit so far
bool[] watchdog_hold          # per arm (realtime): true while the safe hold is applied (coordinated: all arms or none)
float64 step_wall_time        # wall time of the last integration step (s)
int64 publish_wall_ns         # wall clock (CLOCK_REALTIME, ns since the epoch) when this state was published
