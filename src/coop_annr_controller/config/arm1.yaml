# Controller of arm 1, paper settings (Sec. 4.2). Run in namespace /arm1:
#   ros2 run coop_annr_controller controller --ros-args -r __ns:=/arm1 --params-file arm1.yaml
# Override e.g. -p law:=pid  -p trajectory:=straight  -p variant:=literal
/**:
  ros__parameters:
    arm: 1
    law: annr            # annr | pid | erc
    variant: ""          # annr: working (default) | literal
    believed_base: [-0.39, 0.01]   # nominal (inaccurate) base; the truth is (±0.4, 0)
    trajectory: circle   # circle | straight | hold | JSON object
    rate: 250.0
    mode: lockstep
    gains: "{}"          # JSON overrides, e.g. '{"K_P": [8000, 8000, 3000]}'
