# The paper's parameters for Experiment 2 (Ho et al. 2016, Section 4; `pedirl reproduce exp2` uses the same):
# lambda = 2 (a temperature: larger = more random), alpha = 1, p_min = 1e-6, l_max = 11.
# The observers use the same lambda; the pragmatic observer's teacher the same alpha, l_max and p_min.
/**:
  ros__parameters:
    world: exp2
    lambda: 2.0
    alpha: 1.0
    l_max: 11
    p_min: 1.0e-06
/show/planner:
  ros__parameters:
    mode: showing
/do/planner:
  ros__parameters:
    mode: doing
