# A dim scene: the renderer's ambient / diffuse / specular coefficients times lowlight.light_level,
# then the physical sensor's noise (shot, read, quantisation; lowlight.full_well / read_noise /
# bits). Needs lowlight.mode=physical:  lowlight=physical sim/lighting=dim_scene
defaults:
  - image_model
  - _self_

how: dim_scene
