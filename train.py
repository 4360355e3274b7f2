"""The main job of selfprior-mj.

Until the agent exists (issue 4), the main job renders a random-policy (motor babbling) episode
of the paper's body with a sticker attached at step 100, to ``videos/random_policy.mp4``. Later
issues replace it with headless training, evaluation and a reaching video.

    python train.py [--task sticker_reach] [--seed 0] [--steps 1000] [--out videos/...]
"""

from __future__ import annotations

import argparse
import sys

from selfprior_mj import cli


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cli.add_video_arguments(parser)
    args = parser.parse_args()
    args.command = "video"
    try:
        return cli.video(args)
    except (cli.backend.RenderingUnavailable, ValueError, KeyError, TypeError) as err:
        print(f"train.py: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
