"""``python -m vergnet.data.synthetic --out data/synthetic --num-images 300 --layout cornell``."""

from vergnet.data.synthetic.generate import main

main()
