"""The ``sgpo`` command: rl-zoo3 with GenPO and SteerGenPO registered and the project's configs as defaults.

sgpo train --algo {ppo,genpo} --env ENV [--resume RUN_DIR] [rl-zoo3 train flags]
sgpo steer --env ENV --base RUN_DIR [--resume RUN_DIR] [--validation-episodes K | --last-checkpoint]
                [--validate-on return|paths [--turn-speed V] [--reachable-turns]] [rl-zoo3 train flags]
sgpo pipeline [--env ENV (Hopper-v5)] [--seed S] [--n-timesteps N] [--steer-timesteps M] [--log-folder DIR]
sgpo eval --env ENV --run RUN_DIR [--episodes K] [--ppo-run RUN_DIR]
sgpo track --env ENV --run RUN_DIR [--command VX VY WZ] [--episodes K]   (velocity tasks, held command)
sgpo study STUDY.yml [--workers N | --executor ray [--address ADDR]] [--report]   (cells: tasks x methods x seeds x settings)
sgpo export RUN_DIR|MODEL.zip|BUNDLE.zip [--env ENV] --format onnx|torchscript -o FILE
sgpo paths --env ENV --run RUN_DIR [--run ...] [--paths NAME ...] [--path-file F] [--episodes K] [-o DIR] [--record]
sgpo robustness --env ENV --run RUN_DIR [--run ...] [--pushes M ...] [--noise-scales K ...] [--paths] [-o DIR]
sgpo plot --algo ALGO --env ENV [--env ...] -f LOG_DIR [-x steps|episodes|time] [-y reward|length|success] [-o PNG]
sgpo enjoy | record-video [rl-zoo3 flags]      (for ppo, genpo and steergenpo runs)
"""

import argparse
import sys
import zipfile

import yaml

from sgpo_envs.tasks.assets import MissingRobotAssetsError
from sgpo_sb3.commands import COMMANDS
from sgpo_sb3.commands.arguments import trust_packages
from sgpo_sb3.common.extras import MissingExtraError

# what a command refuses with rc 2 and one line: bad input, unreadable files, a missing extra
USER_ERRORS = (ValueError, OSError, zipfile.BadZipFile, yaml.YAMLError, MissingExtraError, MissingRobotAssetsError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sgpo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_arguments(commands.add_parser(command.name, help=command.help, add_help=command.add_help))
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    command = next(command for command in COMMANDS if command.name == args.command)
    if rest and not command.takes_zoo_flags:
        parser.error(f"unrecognized arguments: {' '.join(rest)}")
    try:
        trust_packages(getattr(args, "trust_packages", []))
        code = command.run(args, rest)
    except USER_ERRORS as error:
        print(f"sgpo {args.command}: error: {error}", file=sys.stderr)
        return 2
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
