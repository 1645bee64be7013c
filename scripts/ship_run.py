"""Copy a run folder into pretrained/ as a small, self-contained controller (``sgpo_sb3.zoo.shipping``: what is copied
and how).

    python scripts/ship_run.py RUN_DIR pretrained/<algo>/ --env ENV [--name <ENV>_<id>] [--base pretrained/genpo/<base>]
        [--checkpoint STEPS]
"""

import argparse
from pathlib import Path

from sgpo_sb3.zoo.shipping import ship


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("destination", type=Path, help="pretrained/<algo>/")
    parser.add_argument("--env", required=True)
    parser.add_argument("--name", help="the shipped folder's name (default: the run folder's), e.g. <ENV>_2")
    parser.add_argument("--base", type=Path, help="a steer run: the shipped folder of its GenPO base (pretrained/genpo/...)")
    parser.add_argument("--checkpoint", type=int, help="a ppo or genpo run: ship its checkpoint of this many env steps")
    args = parser.parse_args()
    try:
        target = ship(args.run, args.destination, args.env, args.name, args.base, args.checkpoint)
    except (FileExistsError, FileNotFoundError, ValueError) as error:
        parser.error(str(error))  # rc 2, nothing written (ship removes what a refused ship began)
    print(f"shipped {target}")


if __name__ == "__main__":
    main()
