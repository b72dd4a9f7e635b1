"""The ``cprm`` command group, its error handling and the options commands share.

Exit status: 0 success, 1 planning found no path (results still written), 2 bad input
(one line on stderr, no traceback).

Library errors name config fields (``worlds must be >= 1``); every command here runs
through :class:`CprmCommand`, which rewrites such a field into the flag the user typed
(``--worlds must be >= 1``) using the command's own options.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import click
import numpy as np

from cprm import __version__
from cprm.errors import CprmInputError


class CprmCommand(click.Command):
    """A command whose field errors name its flags."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except CprmInputError as exc:
            raise flag_error(exc, self) from None


class CprmGroup(click.Group):
    """A group whose commands and subgroups are :class:`CprmCommand` / :class:`CprmGroup`."""

    command_class = CprmCommand
    group_class = type


def flag_error(exc: CprmInputError, command: click.Command) -> CprmInputError:
    """``exc`` with its field name replaced by the command's flag for that field."""
    flags = {p.name: p.opts[0] for p in command.params if isinstance(p, click.Option) and p.opts}
    return exc.with_flag(flags)


def command(name: str | None = None, **kwargs: Any) -> Callable[[Callable[..., Any]], click.Command]:
    """``click.command`` for cprm: the command's field errors name its flags."""
    return click.command(name, cls=CprmCommand, **kwargs)


@click.group(cls=CprmGroup)
@click.version_option(__version__, prog_name="cprm")
def cli() -> None:
    """Learned Critical Probabilistic Roadmaps."""


def parse_state(text: str, what: str) -> np.ndarray:
    """A state typed as comma-separated numbers."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise CprmInputError(f"--{what} {text!r} must be comma-separated numbers, e.g. 0.1,0.5") from None
    return np.array(values)


def plural(count: int, noun: str) -> str:
    """``1 shard``, ``2 shards``."""
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"


gamma_multiplier_option = click.option(
    "--gamma-multiplier", "gamma_multiplier", type=float, default=1.1, show_default=True,
    help="PRM* radius multiplier: gamma = this x gamma*.",
)
resolution_option = click.option(
    "--resolution", type=float, default=None, help="Motion-check step (default: 0.005 x the world's longest side)."
)


def options(*decorators: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """Apply several click options in the order written."""

    def apply(f: Any) -> Any:
        for option in reversed(decorators):
            f = option(f)
        return f

    return apply


def main(argv: list[str] | None = None) -> None:
    """Console entry point: bad input becomes one line on stderr and exit status 2."""
    try:
        cli.main(args=argv, prog_name="cprm", standalone_mode=False)
    except CprmInputError as exc:
        click.echo(f"cprm: error: {exc}", err=True)
        sys.exit(2)
    except MemoryError:
        click.echo("cprm: error: out of memory: the job is too large for this machine "
                   "(lower --n, --worlds or the grid size)", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("cprm: aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        if isinstance(exc, getattr(click.exceptions, "NoArgsIsHelpError", ())):
            click.echo(exc.format_message(), err=True)  # bare `cprm` / `cprm world`: the help text
        else:
            # Some click messages (e.g. a missing Choice option) span lines; keep one.
            click.echo(f"cprm: error: {' '.join(exc.format_message().split())}", err=True)
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
