"""What the commands share of click: the group that lists its commands in order, and the path type.

:class:`Group` lists its commands in the order they were added, the plain commands before the
groups (``iasmon --help`` lists them as :data:`service.cli.SUMMARIES` does), where click would sort
them by name. Imports click only: ``iasmon --help`` builds its root group from here.
"""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["PATH", "Group"]

#: A file or folder name, given to the command as a :class:`pathlib.Path` (not checked to exist:
#: the command says what is wrong with it).
PATH = click.Path(path_type=Path)


class Group(click.Group):
    """A group whose commands are listed as added, the sub-groups last; its sub-groups are Groups."""

    group_class = type

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(self.commands, key=lambda name: isinstance(self.commands[name], click.Group))
