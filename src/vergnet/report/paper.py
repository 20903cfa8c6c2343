"""The paper's published numbers, in one place (VERGNet, Tables I-III, Fig. 10 text, Sec. IV-E).

Accuracies are in percent, times in milliseconds per image (the paper's RTX 3090). Nothing here is
computed: each constant is copied from the paper (``/work/shared/paper``, GUIDE §1).
"""

from __future__ import annotations

# Tables I (Cornell) and II (Jacquard): accuracy % at g = 1.2, 1.5, 1.8, and speed in ms.
PAPER_GAMMAS = (1.2, 1.5, 1.8)
PAPER_BY_GAMMA = {
    "alexnet": {"cornell": (72.3, 68.3, 63.1), "jacquard": None, "ms": 76.0},
    "ggcnn2": {"cornell": (87.6, 83.1, 80.9), "jacquard": (78.1, 77.5, 76.8), "ms": 20.0},
    "grconvnet": {"cornell": (97.2, 96.1, 95.5), "jacquard": (88.9, 87.8, 84.6), "ms": 20.0},
    "grconvnet2": {"cornell": (97.7, 97.3, 96.9), "jacquard": (89.6, 87.4, 85.7), "ms": 20.0},
    "vergnet": {"cornell": (98.9, 98.3, 97.7), "jacquard": (91.2, 90.6, 90.2), "ms": 53.0},
}
PAPER_DEVICE = "RTX 3090"

# Table III: (modality, B_FE) -> (Cornell, Jacquard). The paper does not state g; its RGB-D + B_FE
# row equals VERGNet at g = 1.5 in Tables I/II, so this run is compared at g = 1.5.
PAPER_ABLATION = {
    ("depth", False): (94.4, 88.9),
    ("rgbd", False): (97.7, 89.2),
    ("rgbd", True): (98.3, 90.6),
}
PAPER_ABLATION_GAMMA = 1.5
PAPER_FORMAT_INDEX = {"cornell": 0, "jacquard": 1}  # column of PAPER_ABLATION per data format

# The paper's test sets: a 90 / 10 image-wise split of Cornell (885 images) and Jacquard (54k).
PAPER_DATASET_IMAGES = {"cornell": 885, "jacquard": 54_000}
PAPER_TEST_FRACTION = 0.1

# Fig. 10 (VERGNet, Jacquard), the two series its text quotes: accuracy at g = 1.2, 1.5, 1.8.
PAPER_FIG10_TEXT = {"IoU>0.35": (88.1, 87.9, 87.5), "angle<25°": (89.7, 89.0, 89.2)}

# Sec. IV-E, real robot (UR5, Backyard E140 gripper, RealSense): average grasp success rate % over
# 20 objects x 10 grasps, VERGNet after fine-tuning on 111 low-light images; [12] is GR-ConvNet.
PAPER_ROBOT = {"vergnet": 94.6, "grconvnet": 87.4}
PAPER_ROBOT_OBJECTS = 20
PAPER_ROBOT_GRASPS_PER_OBJECT = 10
PAPER_ROBOT_FINETUNE_IMAGES = 111
PAPER_ROBOT_SETUP = (
    "real robot (UR5, Backyard E140 gripper, RealSense camera, shade cloth for low light), "
    f"{PAPER_ROBOT_OBJECTS} objects × {PAPER_ROBOT_GRASPS_PER_OBJECT} grasps, VERGNet fine-tuned "
    f"on {PAPER_ROBOT_FINETUNE_IMAGES} low-light images; success = the object does not fall "
    "during the whole grasp; 'repetitive experiments' averaged (94.6 % of 200 is not a whole count)"
)


def paper_test_images(fmt: str) -> int | None:
    """About how many test images the paper's 10 % split of dataset ``fmt`` holds (None: unknown)."""
    total = PAPER_DATASET_IMAGES.get(fmt)
    return round(total * PAPER_TEST_FRACTION) if total else None
