"""The robot experiment in physics simulation (pybullet): scenes, camera, gripper, trials, data.

Modules, in the order data flows: ``config`` (every setting), ``objects`` (the catalogue and its
object-wise split), ``textures``, ``scene`` (a scene from a seed, the world it is built in),
``camera`` (pinhole RGB-D camera, depth noise), ``lighting`` (low light: image model or dim
scene), ``gripper`` (a parallel-jaw gripper moved as a free body), ``grasping`` (pixels -> world
grasp, one executed grasp and its outcome), ``trial`` (observe, detect, grasp: one trial or one
clutter scene), ``runner`` (``simulate``: trials in worker processes, results.jsonl,
summary.json), ``labels`` and ``dataset`` (a Jacquard-format dataset labelled by simulated
grasps).
"""
