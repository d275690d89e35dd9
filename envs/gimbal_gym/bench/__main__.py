"""``python -m gimbal_gym.bench``: the same as ``gimbal-gym bench``."""

import sys

from gimbal_gym.cli import main

sys.exit(main(["bench", *sys.argv[1:]]))
