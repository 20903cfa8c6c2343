# @package lowlight
# The paper's low-light model (Sec. IV-A): I_low = I^g + N(noise_mean, noise_std), clipped to [0, 1].
# Every default (noise_std 0.03 and why) lives in vergnet/data/lowlight.py: LowLightConfig; the
# presets g1.2 / g1.5 / g1.8 inherit from this file and differ only in gamma. One address for every
# tool: lowlight.gamma=1.33 (train, eval, make_lowlight, simulate).
defaults:
  - /schema/lowlight@_here_
  - _self_
mode: gamma
