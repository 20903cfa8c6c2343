# B_FE on: L_enhance = L_sc + α L_ce + β L_ccd + γ L_als (Eq. 15), for models that have the
# enhancement branch (VERGNet); ignored by the others. Keys (vergnet/losses/config.py:
# EnhancementConfig): exposure_weight α = 10, color_weight β = 5, smoothness_weight γ = 1600 (named
# after their terms, so that "gamma" means one thing here: lowlight.gamma), exposure_level E = 0.6
# (Zero-DCE) or clean_mean (each image's own clean mean grey level, the paper's wording).
defaults:
  - /schema/enhancement@_here_
  - _self_
enabled: true
