# Internal (squeeze) wrench on the held object, ground truth from the plant simulator.
# Symmetric decomposition (Uchiyama & Dauchez 1988): f_int = (f_1 - f_2) / 2, where f_i is the
# force grasp i applies to the object. See docs/physics.md.

std_msgs/Header header     # stamp: sim time
uint64 step                # sim step k
float64 squeeze            # f_int along the unit vector from grasp 1 to grasp 2 (N); > 0 compresses
float64 shear              # f_int perpendicular to that line (N)
float64 moment             # internal moment (m_1 - m_2) / 2 about the disc centre (N m)
float64 magnitude          # |f_int| = sqrt(squeeze^2 + shear^2) (N)
