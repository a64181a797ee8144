# The identity of one run, published once by the plant sim at start on /sim/run, latched
# (reliable, transient local, depth 1), so a node that starts later still gets it. Controllers and
# the recorder bind to the first run id they see and reject messages of any other run; a second sim
# on the same ROS_DOMAIN_ID sees this one and refuses to start. Mix-up protection, not security.

std_msgs/Header header     # stamp: sim time at start (0)
string run_id              # random 128-bit id (32 hex digits), new every time a sim starts
int32 domain_id            # ROS_DOMAIN_ID the sim runs on
string mode                # lockstep | realtime
float64 rate               # control rate (Hz)
uint32[] arms              # arm ids of the graph
string host                # host name of the sim
int32 pid                  # process id of the sim
int64 start_wall_ns        # wall clock at start (CLOCK_REALTIME, ns since the epoch)
float64 duration           # planned simulated time (s); 0 = until stopped
float64[3] initial_pose    # the disc's pose at start [x (m), y (m), R (rad)]: a trajectory must start here
bool authenticated         # commands and estimates must carry a MAC of the run key (coop_common.auth)
