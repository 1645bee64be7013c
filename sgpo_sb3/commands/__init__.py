"""The ``sgpo`` commands: each module defines its commands' arguments and what runs them (``Command`` records);
``sgpo_sb3.cli`` builds the parser from them and dispatches."""

from sgpo_sb3.commands.arguments import Command
from sgpo_sb3.commands.evaluating import EVALUATING
from sgpo_sb3.commands.exporting import EXPORTING
from sgpo_sb3.commands.studies import STUDIES
from sgpo_sb3.commands.training import TRAINING, ZOO_PASSTHROUGH

COMMANDS: tuple[Command, ...] = (*TRAINING, *EVALUATING, *EXPORTING, *STUDIES, *ZOO_PASSTHROUGH)

__all__ = ["COMMANDS", "Command"]
