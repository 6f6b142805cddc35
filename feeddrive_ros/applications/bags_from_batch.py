"""Identification experiments on the simulated plant, written straight to rosbag2 bags.

The same closed loop as the nodes (:func:`~feeddrive_ros.core.simulation.run_closed_loop`:
plant, reference, the PD + observer controller of Sec. 3.4, on the nodes' one-trial
``step_scalar`` kernels), without DDS: a bag of the 80 s sine experiment takes seconds
instead of a minute. The bag holds what the recorder
would store: ``/joint_states`` (stamp t_k, position, velocity, effort = the force held
over the period that ended at t_k) and ``/reference`` (one JointTrajectory with every
point, as the trajectory node sends it in batch mode, or one point per message as in
its stream mode), stamped in simulated time.

Used by the identifier's tests (truths that differ from Table 1) and the campaign.
"""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from ..core.axis import AxisParams
from ..core.contouring import ContouringController, ControllerConfig
from ..core.friction import FrictionMap
from ..core.plant import PlantConfig, SimulatedPlant
from ..core.simulation import RunLog, run_closed_loop
from ..core.trajectory import PRESETS, TrajectorySpec, generate
from ..io.bags import BagWriter, typestore

#: Sec. 3.4 identification controller: eq. (4) per axis, 1600 s^-2 / 80 s^-1, observer on
IDENTIFICATION_GAINS = {'k_v': (80.0, 80.0), 'k_p': (1600.0, 1600.0)}


def simulate(spec: TrajectorySpec | str, truth: Sequence[AxisParams],
             plant: PlantConfig = PlantConfig(), truth_model: str = 'gaussian',
             kernels: str | None = None) -> RunLog:
    """Run the identification controller on the simulated plant with ``truth``.

    Parameters
    ----------
    spec : TrajectorySpec or str
        The experiment (a preset name such as ``paper_sine`` or ``paper_sweep``).
    truth : sequence of AxisParams
        Per axis: nominal mass and the plant's friction curve (``truth_model`` of it).
    kernels : {'array', 'scalar'}, optional
        As for :func:`~feeddrive_ros.core.simulation.run_closed_loop`; by default the
        nodes' one-trial kernels where they apply (two axes, a FrictionMap truth).
    """
    spec = PRESETS[spec] if isinstance(spec, str) else spec
    ref = generate(spec)
    mass = [a.mass for a in truth]
    n = len(truth)
    cfg = ControllerConfig(mass=tuple(mass), k_v=IDENTIFICATION_GAINS['k_v'][:n],
                           k_p=IDENTIFICATION_GAINS['k_p'][:n], law='pd',
                           friction_compensation='none', disturbance_observer=True,
                           period=plant.period, max_force=(500.0,) * n)
    ctl = ContouringController(cfg, None)
    sim = SimulatedPlant(mass, FrictionMap.for_axes(truth_model, truth), plant,
                         initial_position=ref.p[0])
    if kernels is None:
        kernels = 'scalar' if ctl.scalar_capable and sim.scalar_capable else 'array'
    return run_closed_loop(ref, ctl, sim, kernels=kernels)


REFERENCE_MODES = ('batch', 'stream', 'none')


def write_bag(path: str | os.PathLike, log: RunLog, names: Sequence[str],
              storage: str = 'mcap', reference: str = 'batch', progress=None) -> None:
    """Write ``log`` as a rosbag2 bag: ``/joint_states`` and ``/reference``.

    ``reference`` is ``batch`` (one JointTrajectory with every point, as the trajectory
    node's batch mode sends it), ``stream`` (one point per message at each stamp, its
    stream mode) or ``none``. ``progress(k, n)`` is called every 100 000 samples.
    """
    if reference not in REFERENCE_MODES:
        raise ValueError(f'reference must be one of {", ".join(REFERENCE_MODES)} '
                         f'(got {reference!r})')
    ts = typestore()
    T = ts.types
    Time, Header = T['builtin_interfaces/msg/Time'], T['std_msgs/msg/Header']
    Duration = T['builtin_interfaces/msg/Duration']
    JointState, JT = T['sensor_msgs/msg/JointState'], T['trajectory_msgs/msg/JointTrajectory']
    Point = T['trajectory_msgs/msg/JointTrajectoryPoint']
    names = list(names)
    ns = np.round(np.asarray(log.t) * 1e9).astype(np.int64)

    def stamp(k):
        return Time(sec=int(ns[k] // 10**9), nanosec=int(ns[k] % 10**9))

    def point(k, after):
        return Point(positions=log.ref_p[k], velocities=log.ref_v[k],
                     accelerations=log.ref_a[k], effort=np.zeros(0),
                     time_from_start=Duration(sec=int(after // 10**9),
                                              nanosec=int(after % 10**9)))
    writer = BagWriter(path, storage=storage)
    try:
        js = writer.add_topic('/joint_states', JointState.__msgtype__)
        ref = writer.add_topic('/reference', JT.__msgtype__) if reference != 'none' else None
        if reference == 'batch':
            msg = JT(header=Header(stamp=Time(sec=0, nanosec=0), frame_id=''),
                     joint_names=names, points=[point(k, ns[k]) for k in range(ns.size)])
            writer.write(ref, int(ns[0]), ts.serialize_cdr(msg, JT.__msgtype__))
        for k in range(ns.size):
            hdr = Header(stamp=stamp(k), frame_id='')
            msg = JointState(header=hdr, name=names, position=np.asarray(log.position[k], float),
                             velocity=np.asarray(log.velocity[k], float),
                             effort=np.asarray(log.effort[k], float))
            writer.write(js, int(ns[k]), ts.serialize_cdr(msg, JointState.__msgtype__))
            if reference == 'stream':
                msg = JT(header=hdr, joint_names=names, points=[point(k, 0)])
                writer.write(ref, int(ns[k]), ts.serialize_cdr(msg, JT.__msgtype__))
            if progress is not None and k % 100000 == 0:
                progress(k, ns.size)
    finally:
        writer.close()


def record(path: str | os.PathLike, spec: TrajectorySpec | str, truth: Sequence[AxisParams],
           plant: PlantConfig = PlantConfig(), storage: str = 'mcap',
           reference: str = 'batch') -> RunLog:
    """:func:`simulate` and :func:`write_bag` in one call; returns the log."""
    log = simulate(spec, truth, plant)
    write_bag(path, log, [a.name for a in truth], storage, reference)
    return log
