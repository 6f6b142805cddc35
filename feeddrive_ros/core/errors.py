"""Errors raised by the core when a value is invalid.

The core raises where a bad value is first seen, naming the parameter (as a dotted
key such as ``x.friction.gaussian.positive.width``), the value and the reason. The
node edge turns these into refused parameter updates, log lines or exit codes.
"""

from __future__ import annotations

from typing import Any


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range.

    Parameters
    ----------
    key : str
        Dotted name of the offending parameter or file key.
    reason : str
        What is wrong, in a few words.
    value : object, optional
        The offending value (omitted from the message for missing keys).
    source : str, optional
        Where the value came from: a file path, ``"parameters"``...
    """

    _MISSING = object()

    def __init__(self, key: str, reason: str, value: Any = _MISSING, source: str = '') -> None:
        self.key = key
        self.reason = reason
        self.value = value
        self.source = source
        where = f'{source}: ' if source else ''
        got = '' if value is ConfigError._MISSING else f' (got {value!r})'
        super().__init__(f"{where}'{key}' {reason}{got}")

    def __reduce__(self):
        # rebuildable in another process (a campaign worker raising it)
        return (type(self), (self.key, self.reason, self.value, self.source))

    def with_source(self, source: str) -> 'ConfigError':
        """Return a copy of this error that names ``source``."""
        return ConfigError(self.key, self.reason, self.value, source)
