# How far the run has come, published by the plant sim on /sim/progress once per simulated second and when the
# run finishes, latched (reliable, transient local, depth 1). It is data for runners and tests (coop_bringup
# graph times its faults from it), not telemetry: it is not recorded.

std_msgs/Header header     # stamp: sim time of `step`
string run_id              # RunInfo.run_id
uint64 step                # steps integrated so far
uint64 steps               # steps of the whole run (0: it runs until stopped)
float64 held_time          # sim time spent in the safe hold so far (s)
bool finished              # the run is over (the same moment as RunState.finished)
