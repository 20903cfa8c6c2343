# @package lowlight
# Physically based low light (vergnet/data/lowlight.py: darken_physical): the scene light level
# scales the expected photo-electrons (full_well per full-scale pixel); Poisson shot noise, Gaussian
# read noise (electrons) and quantisation to `bits` follow. Defaults: LowLightConfig.
defaults:
  - /schema/lowlight@_here_
  - _self_
mode: physical
