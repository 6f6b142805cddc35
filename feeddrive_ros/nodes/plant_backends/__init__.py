"""The ``plant`` node's backends behind one interface (:class:`~.base.PlantBackend`):
the simulated plant in lockstep (:mod:`.lockstep`) or on the wall clock
(:mod:`.wallclock`), and CiA 402 drives over CANopen (:mod:`.cia402`). Each takes one
frozen configuration object (:mod:`.config`), validated when it is made."""

from .base import PlantBackend, PlantIO, StatusContext
from .cia402 import Cia402PlantBackend
from .config import (
                     BACKENDS,
                     MODES,
                     Cia402PlantConfig,
                     LockstepConfig,
                     SimPhysics,
                     WallClockConfig,
                     backend_kind,
)
from .lockstep import LockstepBackend
from .wallclock import WallClockBackend

#: ``backend_kind(backend, mode)`` -> the backend's class
BACKEND_CLASSES = {'lockstep': LockstepBackend, 'wallclock': WallClockBackend,
                   'cia402': Cia402PlantBackend}

__all__ = ['BACKENDS', 'BACKEND_CLASSES', 'MODES', 'Cia402PlantBackend', 'Cia402PlantConfig',
           'LockstepBackend', 'LockstepConfig', 'PlantBackend', 'PlantIO', 'SimPhysics',
           'StatusContext', 'WallClockBackend', 'WallClockConfig', 'backend_kind']
