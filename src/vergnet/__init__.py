"""vergnet: reproducible robotic grasp detection under low light (VERGNet and its baselines).

Importing the package imports nothing else, so the robot path (``vergnet.inference``) starts
fast: the entry points register the OmegaConf resolvers and config schemas themselves
(``vergnet.configs.register()``, or ``vergnet.config.register_resolvers()``).
"""

__version__ = "0.1.0"
