"""Per-axis motion limits (``<axis>.limits.{velocity,acceleration,jerk}``, SI).

One definition for the feed planner (:mod:`.feed`) and for the references the
trajectory node refuses (:mod:`.trajectory`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class AxisLimits:
    """One axis' limits for the planner (``<axis>.limits.*`` of the per-axis file)."""

    velocity: float = 0.05          # m/s
    acceleration: float = 1.0       # m/s^2
    jerk: float = 20.0              # m/s^3

    KEYS = ('velocity', 'acceleration', 'jerk')

    @classmethod
    def from_mapping(cls, m: Any, key: str = 'limits') -> 'AxisLimits':
        """Validate a ``limits`` mapping (any subset of the keys; the rest default)."""
        if not isinstance(m, Mapping):
            raise ConfigError(key, 'must be a mapping with velocity, acceleration, jerk', m)
        vals = {}
        for k, v in m.items():
            if k not in cls.KEYS:
                raise ConfigError(f'{key}.{k}', f'is not a limit (one of {", ".join(cls.KEYS)})')
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise ConfigError(f'{key}.{k}', 'must be a number', v)
            v = float(v)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f'{key}.{k}', 'must be a finite number > 0', v)
            vals[k] = v
        return cls(**vals)

    @classmethod
    def from_axis(cls, axis) -> 'AxisLimits | None':
        """The limits of an :class:`~feeddrive_ros.core.axis.AxisParams`, None when absent."""
        sec = (axis.extra or {}).get('limits')
        return None if sec is None else cls.from_mapping(sec, f'{axis.name}.limits')

    def validate(self, axis: str) -> None:
        """ConfigError naming ``<axis>.limits.<key>`` for a limit that is not > 0 and finite."""
        for k in self.KEYS:
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f'{axis}.limits.{k}', 'must be a finite number > 0', v)


#: The limits of an axis whose file gives none: 0.05 m/s, five times the paper's fastest
#: reference (9.5 mm/s, eq. 13); 1 m/s^2, below the 3.5 m/s^2 the controller's default
#: 200 N max_force gives the paper's 57.65 kg x axis; 20 m/s^3. The sweep's blends need
#: 0.11 m/s^2 and 1.4 m/s^3.
DEFAULT_LIMITS = AxisLimits()
