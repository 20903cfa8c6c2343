# @package lowlight
# The paper's gamma 1.2 (lowlight/gamma.yaml: I_low = I^g + Gaussian noise).
defaults:
  - gamma
  - _self_
gamma: 1.2
