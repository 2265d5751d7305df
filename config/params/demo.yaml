# The demo's parameters (what `pedirl-demo` gives its nodes): planner + observer in show/ and do/, one
# recorder. ros2 run pedirl_ros planner --ros-args -r __ns:=/show --params-file demo.yaml
# Only what differs from the nodes' own defaults is set here (docs/nodes.md lists every parameter).
/**:
  ros__parameters:
    world: exp2
    lambda: 1.0          # Boltzmann temperature (larger = more random), planners and observers alike; not the
                         # paper's 2, at which a literal observer reads most short paths as xxx (docs/model.md)
    l_max: 11            # the planners' maximum trajectory length
    alpha: 1.0
    selection: best      # the most probable demonstration
    seed: 0
    step_period: 0.1     # seconds between two poses
/show/planner:
  ros__parameters:
    mode: showing
/do/planner:
  ros__parameters:
    mode: doing
