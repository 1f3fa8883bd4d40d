"""The ``rig`` command's help text in the style of a Unix tool (issue 27).

typer 0.29 writes a required argument as ``{RUN_ID}`` in the usage line and gives each argument
its Python type (``RUN_ID <str>``) in the Arguments section; neither means anything to an
operator. :class:`Command` is typer's own command class with those two pieces of the help
changed, and :class:`App` a ``typer.Typer`` whose commands use it. Everything else (parsing,
options, errors, completion) is typer's.
"""

from __future__ import annotations

from typing import Any

import typer
from typer.core import TyperCommand


class Command(TyperCommand):
    """A typer command whose help shows an argument by its name alone."""

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        """The usage line's pieces: a required argument as ``RUN_ID`` (optional ones keep ``[ ]``)."""
        pieces: list[str] = super().collect_usage_pieces(ctx)
        return [p[1:-1] if p.startswith("{") and p.endswith("}") else p for p in pieces]

    def format_options(self, ctx: Any, formatter: Any) -> None:
        """The Arguments section by name and help only (no Python type), then typer's Options."""
        args, opts = [], []
        for param in self.get_params(ctx):
            record = param.get_help_record(ctx)
            if record is None:
                continue
            if param.param_type_name == "argument":
                args.append((param.metavar or (param.name or "").upper(), record[1]))
            elif param.param_type_name == "option":
                opts.append(record)
        if args:
            with formatter.section("Arguments"):
                formatter.write_dl(args)
        if opts:
            with formatter.section("Options"):
                formatter.write_dl(opts)


class App(typer.Typer):
    """``typer.Typer`` whose commands are :class:`Command` unless told otherwise."""

    def command(self, *args: Any, cls: type[TyperCommand] | None = None, **kwargs: Any) -> Any:
        return super().command(*args, cls=cls or Command, **kwargs)
