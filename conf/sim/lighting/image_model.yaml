# Normal light in the renderer; the lowlight node (lowlight=g1.5 ...) darkens the rendered image:
# the paper's image model I^g + N(mu, sigma).
how: image_model
ambient: [0.45, 0.65]     # ER_TINY_RENDERER coefficients, drawn per scene
diffuse: [0.35, 0.55]
specular: [0.05, 0.2]
elevation_deg: [45.0, 80.0]
shadow: true
