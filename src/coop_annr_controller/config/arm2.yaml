# Controller of arm 2, paper settings (Sec. 4.2). Run in namespace /arm2:
#   ros2 run coop_annr_controller controller --ros-args -r __ns:=/arm2 --params-file arm2.yaml
# Override e.g. -p law:=pid  -p trajectory.type:=straight  -p variant:=literal  -p gains.kappa:=0.1
# Every parameter, its unit and range: see docs/architecture.md ("Parameters"); all are read-only.
/**:
  ros__parameters:
    arm: 2
    peers: [1]                    # arms whose estimates enter e_s (Eq. 12)
    law: annr                      # annr | pid | erc
    # variant: literal             # default: the law's first (annr: working | literal | learning; pid, erc: paper)
    believed_base: [0.39, 0.0]   # nominal (inaccurate) base [m]; the truth is (±0.4, 0)
    trajectory:
      type: circle                 # circle | straight | hold | sinusoid (then offset, amplitude, frequency, phase)
    rate: 250.0
    mode: lockstep
    # gains:                       # per-law gains (Eq. 21-25 for annr), e.g.
    #   K_P: [8000.0, 8000.0, 3000.0]
