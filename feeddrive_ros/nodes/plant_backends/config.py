"""The configuration objects of the plant's backends: one frozen dataclass per backend,
each validated once, when it is made (``__post_init__``), with errors naming the
``plant`` node's parameter and the refused value.

The node builds them from its parameters (:meth:`PlantNode._build
<feeddrive_ros.nodes.plant.PlantNode._build>`); a change of a live parameter builds a new
one, which the running backend takes with ``reconfigure``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ...core.errors import ConfigError
from ...core.friction import FrictionMap
from ...core.plant import PlantConfig

if TYPE_CHECKING:       # python-can and canopen are imported by the cia402 backend only
    from ...drives.cia402_config import Cia402Config
    from ...drives.master import BusConfig

MODES = ('lockstep', 'wallclock')
BACKENDS = ('sim', 'cia402')
#: python-can interfaces simulated drives may share: never a real bus
SIMULATED_DRIVE_INTERFACES = ('virtual', 'udp_multicast')


def backend_kind(backend: str, mode: str) -> str:
    """``lockstep``, ``wallclock`` (both simulated) or ``cia402``, from the ``backend`` and
    ``mode`` parameters; ConfigError naming the one that is wrong."""
    if backend not in BACKENDS:
        raise ConfigError('backend', 'must be sim or cia402', backend)
    if mode not in MODES:
        raise ConfigError('mode', 'must be lockstep or wallclock', mode)
    if backend == 'cia402':
        if mode != 'wallclock':
            raise ConfigError('mode', 'must be wallclock for the cia402 backend (the drives '
                              'run on real time; SYNC comes at the rate)', mode)
        return 'cia402'
    return mode


@dataclass(frozen=True)
class SimPhysics:
    """The simulated axes (:class:`~feeddrive_ros.core.plant.SimulatedPlant`): nominal
    masses [kg], the true friction, ``sim.*`` and the start position [m] per axis."""

    mass: tuple
    truth: FrictionMap
    plant: PlantConfig
    initial_position: tuple

    def __post_init__(self) -> None:
        x0 = list(self.initial_position)
        if len(x0) != len(self.mass) or not all(math.isfinite(v) for v in x0):
            raise ConfigError('initial_position', f'must have {len(self.mass)} finite entries',
                              x0)
        self.plant.validate()


@dataclass(frozen=True)
class LockstepConfig:
    """The simulated plant owning time (``mode:=lockstep``).

    ``period_ns`` [ns] per step; ``duration`` [s] (0: never done); ``clock_every``:
    steps between ``/clock`` messages; ``resend`` [s] without a command before the sample
    is sent again."""

    physics: SimPhysics
    period_ns: int
    duration: float
    clock_every: int
    resend: float

    def __post_init__(self) -> None:
        if self.clock_every < 1:
            raise ConfigError('clock_period', 'must give at least one step', self.clock_every)


@dataclass(frozen=True)
class WallClockConfig:
    """The simulated plant on real time (``mode:=wallclock``): a loop thread at the rate.

    ``command_timeout_periods``: older commands are replaced by zero force; ``spin`` [s]
    busy-wait before each deadline; ``max_miss_ratio`` of missed deadlines above which
    the rate is reported as not held; ``thread_priority`` SCHED_FIFO, best effort."""

    physics: SimPhysics
    period_ns: int
    duration: float
    command_timeout_periods: int
    spin: float
    max_miss_ratio: float
    thread_priority: int


@dataclass(frozen=True)
class Cia402PlantConfig:
    """CiA 402 drives over CANopen (``backend:=cia402``): the master's configuration, the
    bus, and, with ``simulate_drives``, the physics of drives simulated on the same bus."""

    drives: 'Cia402Config'
    bus: 'BusConfig'
    simulate_drives: bool
    physics: SimPhysics
    duration: float

    def __post_init__(self) -> None:
        if self.simulate_drives and self.bus.interface not in SIMULATED_DRIVE_INTERFACES:
            raise ConfigError('can.simulate_drives', 'needs can.interface virtual or '
                              'udp_multicast (never simulated drives on a real bus)',
                              self.bus.interface)
