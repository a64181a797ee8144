# One arm controller's joint torque command, the answer to one joint state on /arm<i>/joint_states.
# The plant sim accepts exactly one answer per arm per step, only of its own run and only from the
# controller instance it is bound to (a restarted controller is bound once the old instance has been
# silent for the sim's `rebind_after`). With a run key (coop_common.auth) only a command with a valid MAC is
# taken. Rejected commands are counted and never count as the answer.

std_msgs/Header header     # stamp: the stamp of the joint state this command answers (names the step)
string run_id              # RunInfo.run_id of the run this command belongs to
uint64 instance            # random id of the controller process that sent it, fixed for its lifetime
string[] name              # joint names, armN_joint1..3
float64[] effort           # joint torques (N m)
uint8[] mac                # keyed MAC (coop_common.auth) over run id, instance, stamp, names and effort; empty without a run key
