# @package data
# Network input channels: rgd (3): R, G, depth. Redmon & Angelova's AlexNet input, depth in place
# of blue: python src/train.py model=alexnet modality=rgd
modality: rgd
