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


def run_closed_loop(reference: Reference, controller: ContouringController,
                    plant: SimulatedPlant, steps: int | None = None) -> RunLog:
    """Run ``steps`` samples (default: to the end of ``reference``) from plant time 0."""
    buf = ReferenceBuffer(reference.p.shape[1])
    buf.insert(reference)
    period = plant.config.period
    if steps is None:
        steps = int(round(reference.t[-1] / period)) + 1
    logs: dict[str, list] = {k: [] for k in RunLog.__dataclass_fields__}
    for _ in range(steps):
        meas = plant.measure()
        s = buf.sample(meas.t)
        out = controller.step(s.p, s.v, s.a, s.j, meas.position, meas.velocity)
        for k, v in (('t', meas.t), ('position', meas.position), ('velocity', meas.velocity),
                     ('effort', meas.effort), ('command', out.force), ('ref_p', s.p),
                     ('ref_v', s.v), ('ref_a', s.a), ('e_l', out.e_l)):
            logs[k].append(v)
        plant.step(out.force)
    return RunLog(**{k: np.asarray(v) for k, v in logs.items()})
