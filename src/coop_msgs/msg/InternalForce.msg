# Internal (squeeze) wrench on the held object, ground truth from the plant simulator.
# Two grasps: symmetric decomposition (Uchiyama & Dauchez 1988): f_int = (f_1 - f_2) / 2, where f_i is the
# force grasp i applies to the object (docs/physics.md P9). N grasps: the null-space part of the stacked
# grasp wrenches (P10); then squeeze = the mean of pair_squeeze, shear = moment = 0, magnitude = null_space_norm.

std_msgs/Header header     # stamp: sim time
uint64 step                # sim step k
float64 squeeze            # f_int along the unit vector from grasp 1 to grasp 2 (N); > 0 compresses
float64 shear              # f_int perpendicular to that line (N)
float64 moment             # internal moment (m_1 - m_2) / 2 about the disc centre (N m)
float64 magnitude          # |f_int| = sqrt(squeeze^2 + shear^2) (N)
float64 null_space_norm    # ||(I - G+ G) F||, stacked grasp wrenches with moments / r (N), any number of grasps
uint8[] pair_first         # neighbouring grasp pairs on the rim (arm ids), pair i = (pair_first[i], pair_second[i])
uint8[] pair_second
float64[] pair_squeeze     # squeeze of each pair: (f_int,i - f_int,j)/2 along grasp i -> grasp j (N); > 0 compresses
