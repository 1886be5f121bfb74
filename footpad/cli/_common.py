"""Helpers shared by the CLI modules."""

from __future__ import annotations

import functools
import sys
from typing import Any, Callable, TypeVar

import typer

F = TypeVar("F", bound=Callable[..., Any])


def footpad_errors(func: F) -> F:
    """Turn a FootpadError into 'footpad: error: ...' on stderr and exit code 1;
    Ctrl-C into exit code 130."""
    from ..errors import FootpadError

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except FootpadError as exc:
            typer.echo(f"footpad: error: {exc}", err=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt:
            typer.echo("footpad: interrupted", err=True)
            raise typer.Exit(130) from None

    return wrapper  # type: ignore[return-value]
