# The run's supervisory state, published by the plant sim on /sim/run_state whenever it changes
# (and once at start), latched (reliable, transient local, depth 1): a controller that (re)starts
# during a safe hold learns it at once. While `hold` is true every arm is held about its pose at the
# fault (coordinated safe hold) and the controllers freeze their desired trajectory; afterwards they
# follow the re-timed trajectory x_d(t - held_time). docs/architecture.md, "Faults and restarts".

std_msgs/Header header     # stamp: sim time of the change
string run_id              # RunInfo.run_id
uint64 step                # the step from which this state holds
bool hold                  # true while the coordinated safe hold is on
float64 held_time          # sim time spent in holds before `step` (s): trajectory time = t - held_time
uint32 holds               # safe holds engaged so far in this run
bool finished             # the run is over (duration reached, stopped, diverged, Ctrl-C): nodes with
                           # exit_with_sim (the default) finish their work and exit 0
uint64[] bound_instances   # per arm, in RunInfo.arms order: the controller instance the sim takes commands from
                           # (0: none yet)
uint32[] rebinds           # per arm: how often the sim has rebound it to a new instance (a run state is published
                           # on every rebind); a controller that sees its arm rebound to another instance exits 5
