"""A lab's setup file applied to the simulated task (``footpad demo --config``).

:func:`apply_setup` takes a :class:`~footpad.tools.setup_file.Setup` and a
:class:`~footpad.teleop.task.config.TaskConfig` and returns the config the
task runs with, plus one line per part of the file saying what was applied:

=====================================  ======================================================
the file's                             in the task
=====================================  ======================================================
``[<side>] spec`` (+ overrides)        ``TaskConfig.specs[side]``: the side's twin opens with it
``[safety]`` + ``[safety.<side>]``     ``TaskConfig.safety[side]``: ``footpad.open(url, safety=...)``
``[telefunctioning(.<side>)]``         ``TaskConfig.telefunctioning[side]``: preset, scale, gain,
                                       rotation; origins the file leaves unset are anchored
                                       at the task's poses (pedal tip at the start -> the
                                       arm's ready pose), as for the default paper preset
``[<side>] url`` ``sim://<side>?model=FILE``  ``TaskConfig.models[side]`` (a relative FILE is
                                       looked up next to the setup file first, then in the
                                       working directory); the task's own parameters
                                       (``homed``, ``seed``, ``noise``) stay the demo's, other
                                       parameters of the URL are listed as not applied
``[<side>] url`` of hardware            not used: the task runs on twins (the spec and safety
                                       of that platform still apply to its twin)
``[sensor]``, ``[network]``             not used (the right twin simulates its F/T sensor)
=====================================  ======================================================

Every part the file sets is checked on a twin before the run (the side's twin
is opened with its spec, safety and model, then closed), so a spec, safety
setting or model the twin rejects is a :class:`~footpad.errors.ConfigError`
naming the file and the key.  An explicit ``TaskConfig.model`` (``demo
--model``) wins over the file's right-side model.
"""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from footpad.errors import ConfigError, FootpadError
from footpad.teleop.task.config import TaskConfig

SIDES = ("left", "right")
_TASK_PARAMS = ("homed", "seed", "noise")  #: sim URL parameters the task sets itself


def apply_setup(config: TaskConfig, setup: Any, *, check: bool = True) -> tuple[TaskConfig, list[str]]:
    """``config`` with what ``setup`` (a :class:`~footpad.tools.setup_file.Setup`) gives
    the task, and the lines saying what was applied (see the module docstring).
    ``check``: open each configured side's twin once to validate (errors name the file's key)."""
    from footpad.model.spec import PlatformSpec
    from footpad.safety.config import SafetyConfig

    where = str(setup.path) if setup.path is not None else "setup"
    specs = dict(config.specs)
    safety = dict(config.safety)
    tele = dict(config.telefunctioning)
    models = dict(config.models)
    notes: list[str] = []
    defaults = SafetyConfig()
    for side in SIDES:
        pc = getattr(setup, side)
        # spec
        if pc is not None and pc.spec is not None:
            specs[side] = pc.spec
            same = " (equal to the twin's default)" if pc.spec == PlatformSpec.paper(side) else ""  # type: ignore[arg-type]
            notes.append(f"{side} spec: {pc.spec_source} -- applied to the {side} twin{same}")
        else:
            notes.append(f"{side} spec: none in the file -- the twin's paper spec")
        # safety
        sc = setup.safety_config(side)
        if sc is not None:
            safety[side] = sc
            changed = [f"{f.name} = {_fmt(getattr(sc, f.name))}" for f in fields(sc)
                       if getattr(sc, f.name) != getattr(defaults, f.name)]
            notes.append(f"{side} safety: {', '.join(changed) or 'the defaults'} -- applied "
                         f"(footpad.open(..., safety=...))")
        else:
            notes.append(f"{side} safety: no overrides -- the spec-derived defaults")
        # telefunctioning
        tc = setup.telefunctioning.get(side)
        if tc is not None:
            tele[side] = tc
            parts = [f"preset {tc.preset}"] + [f"{k} {_fmt(getattr(tc, k))}" for k in
                                                ("scale", "gain", "rotation", "platform_origin", "robot_origin")
                                                if getattr(tc, k) is not None]
            unset = [k for k in ("platform_origin", "robot_origin") if getattr(tc, k) is None]
            anchor = f"; {' and '.join(unset)} anchored at the task's poses" if unset else ""
            notes.append(f"{side} telefunctioning: {', '.join(parts)} -- applied{anchor}")
        else:
            notes.append(f"{side} telefunctioning: none in the file -- the paper preset at the task's poses")
        # url: a twin's model
        if pc is not None:
            notes.append(_url_note(setup, side, pc.url, config, models, where))
    if setup.sensor is not None:
        notes.append(f"sensor: {setup.sensor.kind} at {setup.sensor.host}:{setup.sensor.port} -- not used "
                     "(the right twin simulates its F/T sensor; noise: --noise)")
    if getattr(setup, "network", None) is not None:
        notes.append("network: not used (the in-process task opens no network)")
    out = replace(config, specs=specs, safety=safety, telefunctioning=tele, models=models)
    if check:
        check_twins(out, setup)
    return out, notes


def _url_note(setup: Any, side: str, url: str, config: TaskConfig, models: dict[str, str], where: str) -> str:
    from footpad.registry import parse_url

    try:
        parsed = parse_url(url)
    except FootpadError as exc:  # pragma: no cover - the setup file was validated
        raise setup.url_error(side, exc) from None
    if parsed.scheme != "sim":
        return f"{side} url {url}: not used -- the task runs on the twin sim://{side}"
    target = parsed.target.strip("/")
    if target != side:
        raise ConfigError(f"{where}: {side}.url: {url} names the {target!r} twin but is configured as [{side}]; "
                          f"use sim://{side}")
    model = parsed.params.get("model")
    other = sorted(k for k in parsed.params if k not in _TASK_PARAMS + ("model",))
    ignored = sorted(k for k in parsed.params if k in _TASK_PARAMS)
    bits = []
    if model:
        path = resolve_model_path(model, setup.path)
        if side == "right" and config.model:
            bits.append(f"model {model} -- not applied: --model {config.model} wins")
        else:
            models[side] = path
            bits.append(f"model {path} -- applied to the {side} twin")
    if ignored:
        bits.append(f"{', '.join(ignored)} -- set by the task (homed=1, --seed, --noise)")
    if other:
        bits.append(f"parameter(s) {', '.join(other)} -- not applied")
    return f"{side} url {url}: " + ("; ".join(bits) if bits else "the task's twin (nothing to apply)")


def resolve_model_path(model: str, setup_path: Path | None) -> str:
    """A model file named in a setup file's URL: a relative path next to the setup file
    if it exists there, else as given (relative to the working directory)."""
    try:
        p = Path(model).expanduser()
    except RuntimeError:  # "~user" of an unknown user: left as written; opening the twin names it
        p = Path(model)
    if not p.is_absolute() and setup_path is not None:
        candidate = Path(setup_path).parent / p
        if candidate.exists():
            return str(candidate)
    return str(p)


def check_twins(config: TaskConfig, setup: Any) -> None:
    """Open (and close) each side's twin with what ``config`` sets for it -- its spec, then
    with the safety settings, then (a ``sim:`` URL in the file) the file's own URL with
    both, which checks its parameters and model; a part the twin rejects is a
    :class:`ConfigError` naming the setup file's key."""
    import footpad
    from footpad.errors import URLError
    from footpad.registry import parse_url
    from footpad.teleop.task.run import twin_url

    where = str(setup.path) if setup.path is not None else "setup"
    for side in SIDES:
        options: dict[str, Any] = {}
        checks: list[tuple[str, str, dict[str, Any]]] = []
        if side in config.specs:
            options["spec"] = config.specs[side]
            checks.append((f"{side}.spec", twin_url(config, side), dict(options)))
        if side in config.safety:
            options["safety"] = config.safety[side]
            key = f"safety.{side}" if side in setup.safety else "safety"
            checks.append((key, twin_url(config, side), dict(options)))
        pc = getattr(setup, side)
        if pc is not None and parse_url(pc.url).scheme == "sim":
            url = pc.url
            model = parse_url(url).params.get("model")
            if model:  # the path as resolved next to the setup file
                url = url.replace(f"model={model}", f"model={resolve_model_path(model, setup.path)}")
            checks.append((f"{side}.url", url, dict(options)))
        for key, url, opts in checks:
            try:
                footpad.open(url, **opts).close()
            except URLError as exc:
                raise ConfigError(f"{where}: {key}: {exc}") from None
            except FootpadError as exc:
                raise ConfigError(f"{where}: {key}: the {side} twin rejects it: {exc}") from None


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


__all__ = ["apply_setup", "check_twins", "resolve_model_path"]
