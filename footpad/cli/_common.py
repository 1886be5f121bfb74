"""Helpers shared by the CLI modules."""

from __future__ import annotations

import contextlib
import functools
import signal
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Optional, TypeVar

import typer
from typer.core import TyperCommand, TyperGroup

if TYPE_CHECKING:  # pragma: no cover
    from footpad.model.spec import PlatformSpec

F = TypeVar("F", bound=Callable[..., Any])


@contextlib.contextmanager
def ctrl_c_stops() -> Iterator[threading.Event]:
    """Inside the block the first Ctrl-C (SIGINT) only sets the yielded
    event: the command's loop checks it and stops at a step boundary, never
    in the middle of a write (a recording's sample and its bookkeeping, a
    measurement's step).  A second Ctrl-C raises :class:`KeyboardInterrupt`
    as usual (the platforms still close: effort zero).  Outside the main
    thread, where Python runs no signal handler, nothing changes."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    old = signal.getsignal(signal.SIGINT)

    def on_sigint(signum: int, frame: Any) -> None:
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()

    signal.signal(signal.SIGINT, on_sigint)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, old)


# ---------------------------------------------------------------------------
# help that matches behaviour: flags are shown as flags
# ---------------------------------------------------------------------------

def _flags_without_type(params: list[Any]) -> list[Any]:
    """Blank the type column of flag options (``--force``, ``--plot/--no-plot``,
    ``--help``): typer's rich help would show ``<bool>`` there, as if the
    flag took a value (``--force true`` is then a usage error)."""
    for param in params:
        if getattr(param, "is_flag", False) and getattr(param, "metavar", "") is None:
            param.metavar = ""
    return params


class FlagCommand(TyperCommand):
    """A typer command whose help shows boolean flags without a value type."""

    def get_params(self, ctx: Any) -> list[Any]:  # noqa: D102 - click API
        return _flags_without_type(super().get_params(ctx))


class FlagGroup(TyperGroup):
    """A typer group (``footpad``, ``footpad sim``) whose help shows ``--help`` as a flag."""

    def get_params(self, ctx: Any) -> list[Any]:  # noqa: D102 - click API
        return _flags_without_type(super().get_params(ctx))


def use_flag_commands(app: typer.Typer) -> None:
    """Make every command registered on ``app`` (and its sub-apps) a
    :class:`FlagCommand` unless it chose a class itself."""
    for info in app.registered_commands:
        if info.cls is None or info.cls is TyperCommand:
            info.cls = FlagCommand
    for group in app.registered_groups:
        if group.typer_instance is not None:
            use_flag_commands(group.typer_instance)


def usage_error(message: str, param: str) -> typer.BadParameter:
    """A usage error (exit code 2, typer's usage message) for option ``param``."""
    return typer.BadParameter(message, param_hint=param)


def footpad_errors(func: F) -> F:
    """Turn a FootpadError into 'footpad: error: ...' on stderr and exit code 1;
    Ctrl-C into exit code 130."""
    from footpad.errors import FootpadError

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


# ---------------------------------------------------------------------------
# --config / --side: one declaration for every command
# ---------------------------------------------------------------------------

CONFIG_HELP = "Setup TOML describing the bench (see docs/cli.md, examples/setup.toml)."
SIDE_HELP = "Which platform of --config: left or right (needed when the file configures both)."


def config_option(effect: str, *, env: bool = False) -> Any:
    """The ``--config/-c FILE`` option, declared the same way by every command.

    ``effect`` says what this command takes from the setup file; ``env=True``
    adds that ``$FOOTPAD_CONFIG`` is the default (commands that open a
    platform, through :func:`footpad.tools.setup_file.resolve_target`)."""
    text = f"{CONFIG_HELP} {effect}"
    if env:
        text += " Default: $FOOTPAD_CONFIG."
    return typer.Option(None, "--config", "-c", help=text, dir_okay=False)


def side_option(help: str = SIDE_HELP, default: Optional[str] = None) -> Any:
    """The ``--side left|right`` option (``default`` None: from the setup file)."""
    return typer.Option(default, "--side", help=help)


def check_side(side: Optional[str], param: str = "--side") -> Optional[str]:
    """``side`` itself when None, 'left' or 'right'; otherwise a usage error (exit 2)."""
    if side is not None and side not in ("left", "right"):
        raise typer.BadParameter(f"must be left or right, not {side!r}", param_hint=param)
    return side


def load_config(config: Optional[Path]) -> Any:
    """The :class:`footpad.tools.setup_file.Setup` of ``--config`` (None without one).

    Only the explicit option is read here: commands that open no platform do
    not fall back on ``$FOOTPAD_CONFIG``."""
    if config is None:
        return None
    from footpad.tools.setup_file import load_setup

    return load_setup(config)


def setup_spec(setup: Any, side: Optional[str]) -> "PlatformSpec":
    """The spec of ``side`` in ``setup`` (``side=None``: its only platform):
    the file's spec, or the paper default of that side when the file leaves
    it to the backend."""
    from footpad.model.spec import PlatformSpec

    cfg = setup.platform(side)
    return cfg.spec if cfg.spec is not None else PlatformSpec.paper(cfg.side)


def require_platform(url: Optional[str], config: Optional[Path]) -> None:
    """Usage error (exit 2) when a command that opens a platform has neither a
    URL, nor ``--config``, nor ``$FOOTPAD_CONFIG``."""
    import os

    from footpad.tools.setup_file import ENV_VAR

    if not url and config is None and not os.environ.get(ENV_VAR):
        raise typer.BadParameter("give a platform URL (e.g. sim://right?homed=1) or --config SETUP.toml "
                                 f"(or set ${ENV_VAR})", param_hint="URL")


T = TypeVar("T")


def name_the_file(opener: Callable[[], T], url: Optional[str], config: Optional[Path], side: Optional[str]) -> T:
    """``opener()``; when the platform's URL came from a setup file (no
    ``url`` on the command line) and the backend rejects it, the
    :class:`~footpad.errors.URLError` names the file and key
    (``bench.toml: right.url: ...``)."""
    import os

    from footpad.errors import URLError
    from footpad.tools.setup_file import ENV_VAR, load_setup

    try:
        return opener()
    except URLError as exc:
        path = config if config is not None else os.environ.get(ENV_VAR)
        if url or not path:
            raise
        setup = load_setup(path)
        raise setup.url_error(setup.platform(side).side, exc) from None
