# Adam, lr 1e-3 (paper Sec. IV-B). Any torch optimiser works as a partial: optimizer=adamw, or
# optimizer._target_=torch.optim.RAdam; its keys are checked against the optimiser's signature.
_target_: torch.optim.Adam
_partial_: true
lr: 1.0e-3
weight_decay: 0.0
