# Controller of arm 2, paper settings (Sec. 4.2). Run in namespace /arm2:
#   ros2 run coop_annr_controller controller --ros-args -r __ns:=/arm2 --params-file arm2.yaml
# Override e.g. -p law:=pid  -p trajectory:=straight  -p variant:=literal
/**:
  ros__parameters:
    arm: 2
    law: annr            # annr | pid | erc
    variant: ""          # annr: working (default) | literal
    believed_base: [0.39, 0.0]   # nominal (inaccurate) base; the truth is (±0.4, 0)
    trajectory: circle   # circle | straight | hold | JSON object
    rate: 250.0
    mode: lockstep
    gains: "{}"          # JSON overrides, e.g. '{"K_P": [8000, 8000, 3000]}'
