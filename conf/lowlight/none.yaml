# @package lowlight
# Well-lit images, unchanged (e.g. an offline low-light copy, already dark, read as it is).
defaults:
  - /schema/lowlight@_here_
  - _self_
mode: none
