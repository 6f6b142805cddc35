"""The closed loop without ROS: plant, reference and controller, one sample at a time.

This is the same sequence the nodes run over DDS (plant publishes the measurement
at t_k, the controller answers with F_k, the plant holds F_k until t_{k+1}); the
batch engine and the tests call it directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contouring import ContouringController
from .plant import SimulatedPlant
from .trajectory import Reference, ReferenceBuffer


@dataclass
class RunLog:
    """Samples of one run, arrays with a leading time axis (N, ..., n_axes)."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    command: np.ndarray
    ref_p: np.ndarray
    ref_v: np.ndarray
    ref_a: np.ndarray
    e_l: np.ndarray


KERNELS = ('array', 'scalar')


def run_closed_loop(reference: Reference, controller: ContouringController,
                    plant: SimulatedPlant, steps: int | None = None,
                    kernels: str = 'array') -> RunLog:
    """Run ``steps`` samples (default: to the end of ``reference``) from plant time 0.

    Parameters
    ----------
    kernels : {'array', 'scalar'}
        ``'array'``: the vectorised :meth:`ContouringController.step` and
        :meth:`SimulatedPlant.step` (any batch shape; what the batch engine runs, so a
        batch row equals the one-trial run bit for bit). ``'scalar'``: their one-trial
        kernels ``step_scalar``, which the nodes run (faster, the same numbers to
        round-off); both must be ``scalar_capable``.

    Raises
    ------
    ValueError
        If ``kernels`` is not one of :data:`KERNELS`, or is ``'scalar'`` for a controller
        or plant that is not ``scalar_capable`` (the message says why).
    """
    if kernels not in KERNELS:
        raise ValueError(f"kernels: must be one of {', '.join(KERNELS)}, got {kernels!r}")
    scalar = kernels == 'scalar'
    for what, part in (('controller', controller), ('plant', plant)):
        if scalar and part.scalar_unavailable is not None:
            raise ValueError(f'kernels: scalar needs a scalar_capable {what}: '
                             f'{part.scalar_unavailable}')
    buf = ReferenceBuffer(reference.p.shape[1])
    buf.insert(reference)
    period = plant.config.period
    if steps is None:
        steps = int(round(reference.t[-1] / period)) + 1
    logs: dict[str, list] = {k: [] for k in RunLog.__dataclass_fields__}
    meas = plant.measure()
    for _ in range(steps):
        s = buf.sample(meas.t)
        if scalar:
            f_x, f_y, e_t, e_n, _sat = controller.step_scalar(
                s.p, s.v, s.a, s.j, meas.position, meas.velocity)
            force, e_l = (f_x, f_y), (e_t, e_n)
        else:
            out = controller.step(s.p, s.v, s.a, s.j, meas.position, meas.velocity)
            force, e_l = out.force, out.e_l
        for k, v in (('t', meas.t), ('position', meas.position), ('velocity', meas.velocity),
                     ('effort', meas.effort), ('command', force), ('ref_p', s.p),
                     ('ref_v', s.v), ('ref_a', s.a), ('e_l', e_l)):
            logs[k].append(v)
        meas = plant.step_scalar(force) if scalar else plant.step(force)
    return RunLog(**{k: np.asarray(v) for k, v in logs.items()})
