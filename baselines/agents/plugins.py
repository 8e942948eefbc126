"""``--agents module:Class``: the plugin interface for user agents (floor 6).

``module`` is imported (that runs its code: the user asked for it by naming it) and ``Class``
must be a class with ``name``, ``reset(info)`` and ``act(obs, info)``; it is instantiated without
arguments. Nothing else is ever called: a function, a builtin or any other callable
(``os:system``) is refused before it runs.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

__all__ = ["REQUIRED_METHODS", "load_plugin_agent"]

REQUIRED_METHODS = ("reset", "act")


def load_plugin_agent(spec: str) -> Any:
    """Import ``module:Class`` from ``spec``, check it is an agent class and build it."""
    mod_name, _, cls_name = spec.partition(":")
    dotted = all(p.isidentifier() for p in mod_name.split(".")) and all(
        p.isidentifier() for p in cls_name.split(".")
    )
    if not mod_name or not cls_name or not dotted:
        raise ValueError(
            f"agent {spec!r}: expected 'module:Class' (dotted Python names, e.g. "
            "mypkg.agents:MyAgent; a file path is not a module name)"
        )
    try:
        mod = importlib.import_module(mod_name)
    except BaseException as exc:  # the module's own code may raise anything, SystemExit too
        if isinstance(exc, KeyboardInterrupt):
            raise
        raise ValueError(
            f"agent {spec!r}: cannot import module {mod_name!r}: {type(exc).__name__}: {exc}"
        ) from None
    obj: Any = mod
    for part in cls_name.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ValueError(f"agent {spec!r}: module {mod_name!r} has no {cls_name!r}") from None
    if not inspect.isclass(obj):
        raise ValueError(
            f"agent {spec!r}: {mod_name}.{cls_name} is a {type(obj).__name__}, not a class; "
            "--agents module:Class needs a class with name, reset(info) and act(obs, info)"
        )
    missing = [m for m in REQUIRED_METHODS if not callable(getattr(obj, m, None))]
    if not hasattr(obj, "name"):
        missing.insert(0, "name")
    if missing:
        raise ValueError(
            f"agent {spec!r}: class {obj.__qualname__} lacks {', '.join(missing)} "
            "(an agent needs name, reset(info) and act(obs, info))"
        )
    for m in REQUIRED_METHODS:
        params = _positional_count(getattr(obj, m))
        want = 2 if m == "reset" else 3  # self + info / self + obs + info
        if params is not None and params < want:
            raise ValueError(
                f"agent {spec!r}: {obj.__qualname__}.{m} takes {params - 1} argument(s); "
                f"expected {m}({'info' if m == 'reset' else 'obs, info'})"
            )
    try:
        agent = obj()
    except TypeError as exc:
        raise ValueError(f"agent {spec!r}: {obj.__qualname__}() without arguments: {exc}") from exc
    except BaseException as exc:  # the agent's constructor: its failure, reported as input
        if isinstance(exc, KeyboardInterrupt):
            raise
        raise ValueError(
            f"agent {spec!r}: {obj.__qualname__}() raised {type(exc).__name__}: {exc}"
        ) from None
    if getattr(agent, "name", None) in ("agent", None, ""):
        try:
            agent.name = spec
        except AttributeError:
            pass
    if not isinstance(getattr(agent, "name", None), str):
        raise ValueError(
            f"agent {spec!r}: {obj.__qualname__}.name must be a string, got "
            f"{type(agent.name).__name__} {agent.name!r}"
        )
    return agent


def _positional_count(fn: Any) -> int | None:
    """Positional parameters a method accepts (None: any number or unknown)."""
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return None
    n = 0
    for p in sig.parameters.values():
        if p.kind is p.VAR_POSITIONAL:
            return None
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD):
            n += 1
    return n
