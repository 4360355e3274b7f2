"""The main job of selfprior-mj: ``python train.py [options]`` is ``selfprior-mj train
[options]`` (:mod:`selfprior_mj.cli.train`): train the deep active-inference agent headless,
evaluate it, and render a reaching video.

    python train.py                                  # the cpu preset, from scratch
    python train.py --resume runs/cpu-seed0          # carry on after Ctrl-C or a kill
"""

import sys

from selfprior_mj.cli import main

if __name__ == "__main__":
    sys.exit(main(["train", *sys.argv[1:]]))
