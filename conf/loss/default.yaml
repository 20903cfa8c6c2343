# L_total = lam L_grasp + mu L_enhance (Eq. 16; vergnet/losses/config.py: LossConfig holds the
# defaults): kind smooth_l1 (Eq. 10) | mse, reduction of L_grasp over pixels mean | sum (Eq. 9).
defaults:
  - /schema/loss@_here_
  - _self_
