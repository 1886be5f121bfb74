"""Safety supervisor (placeholder until the safety issue lands: returns the
platform unchanged).  The real module provides ``supervise(platform, config)``."""

from __future__ import annotations

from typing import Any


def supervise(platform: Any, config: Any = None) -> Any:
    return platform
