# The recorder's progress, on /recorder/progress: every recorded per-step topic
# has delivered up to `step`. The lockstep sim never publishes a step more than `flow_window` steps ahead of
# it, so no writer's history (depth 100) overwrites a sample the recorder has not received.

std_msgs/Header header     # stamp: sim time of `step`
string run_id              # RunInfo.run_id of the run being recorded
int64 step                 # the minimum over the per-step topics seen so far of the newest step received
uint64 received            # messages received so far (all topics)
