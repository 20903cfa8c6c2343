# Cosine annealing over all training steps (paper Sec. IV-B), stepped every optimiser step.
# T_max: null = the number of training steps (trainer.estimated_stepping_batches).
_target_: torch.optim.lr_scheduler.CosineAnnealingLR
_partial_: true
T_max: null
eta_min: 0.0
