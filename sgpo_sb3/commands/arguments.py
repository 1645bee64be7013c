"""What every ``sgpo`` command shares: the ``Command`` record, argument types, the trust flags, one torch thread."""

import argparse
import os
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import torch as th

from sgpo_sb3.steer.validation import MAX_VALIDATION_EPISODES
from sgpo_sb3.zoo.names import TRUST_VARIABLE
from sgpo_sb3.zoo.steering import TRUST_FLAG


@dataclass(frozen=True)
class Command:
    """One ``sgpo`` command.

    :param name: what follows ``sgpo``
    :param help: the line ``sgpo --help`` shows
    :param add_arguments: adds the command's arguments to its sub-parser
    :param run: ``(args, rest) -> exit code`` (None: 0); ``rest`` holds the arguments the parser did not know
    :param takes_zoo_flags: unknown arguments go to rl-zoo3 (otherwise they are refused)
    :param add_help: the sub-parser answers ``--help`` (False: rl-zoo3 does, for the commands it parses itself)
    """

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, list[str]], Any]
    takes_zoo_flags: bool = False
    add_help: bool = True


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (episode counts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """argparse type: an integer in [low, high]."""

    def parse(text: str) -> int:
        value = positive_int(text) if low >= 1 else int(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in [{low}, {high}], got {value}")
        return value

    return parse


validation_episodes = bounded_int(1, MAX_VALIDATION_EPISODES)  # validation episodes per candidate
seed_int = bounded_int(0, 2**32 - 1)  # a reset seed: numpy's SeedSequence takes no negative one

TRUST_PACKAGE_FLAG = "--trust-package"
TRUST_PACKAGE_HELP = (
    "a package whose classes -params and configs may name (callbacks, wrappers, policies, buffers) besides sgpo's, SB3's, "
    "Gymnasium's and rl-zoo3's (repeatable; its modules are imported)"
)
TRUST_HELP = "load SB3 model zips a run folder leads to although their origin is not checked (unpickling can run code)"


def add_trust_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(TRUST_FLAG, dest="trust_pickles", action="store_true", help=TRUST_HELP)


def add_trust_package_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        TRUST_PACKAGE_FLAG, dest="trust_packages", action="append", default=[], metavar="PACKAGE", help=TRUST_PACKAGE_HELP
    )


def trust_packages(names: list[str]) -> None:
    """``--trust-package`` names, checked, for the name checks of this process (``sgpo_sb3.zoo.names``)."""
    for package in names:
        if not package.isidentifier():
            raise ValueError(f"{TRUST_PACKAGE_FLAG} {package!r}: not a package name")
    if names:
        os.environ[TRUST_VARIABLE] = ",".join(names)


@contextmanager
def one_thread():
    """Single-observation inference: more torch threads only add synchronisation."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    try:
        yield
    finally:
        th.set_num_threads(threads)
