"""A throw flown again for the report's replay: its rendered frames (far and close views)
every few milliseconds around the catch, and its joint angles, torques and phases at the
same instants.

The throw runs again through the same rig (controller, vision, the throw's own image noise),
so it does what the campaign recorded; the replay says so, or says where it did not.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FRAME_STEP_S = 0.005  # one frame every 5 ms
WINDOW_S = (0.30, 0.25)  # frames from 0.30 s before the moment that matters to 0.25 s after
VIEWS = ("view_far", "view_close")
FRAME_SIZE = (240, 180)  # each view [px]


@dataclass(frozen=True)
class Replay:
    """What a replay shows.

    Attributes:
        name, group: the throw and the controller (or family / controller) that flew it.
        record: the record of this run (a dict, as in the campaign's JSON).
        t_s: the instants of the frames [s]; q, q_des: joint angles there [rad], shape
            (frames, joints); tau: torque over its limit [-]; phase: the controller's phase.
        frames: the frame files, relative to the report's folder.
    """

    name: str
    group: str
    record: dict
    t_s: np.ndarray
    q: np.ndarray
    q_des: np.ndarray
    tau: np.ndarray
    phase: list
    frames: list


def moment(record, t: np.ndarray) -> float:
    """The moment a replay centres on: the catch, else the first contact, else mid-run."""
    for key in ("t_catch_s", "first_contact_s"):
        value = record.get(key)
        if value is not None and np.isfinite(value):
            return float(value)
    return float(t[len(t) // 2])


def fly_again(throw, rig, group: str, folder: Path, prefix: str) -> Replay:
    """Run ``throw`` through ``rig`` with its log, and write its frames (JPEG, both views
    side by side) to ``folder`` as ``prefix-NNN.jpg``."""
    from catchmap.evaluation.episode import run_throw
    from catchmap.evaluation.record import Log, record_dict

    log = Log()
    record = record_dict(run_throw(throw, rig=rig, log=log))
    t = np.array(log.t_s)
    if not len(t):
        return Replay(throw.name, group, record, t, *[np.zeros((0, 4))] * 3, [], [])
    centre = moment(record, t)
    wanted = np.arange(centre - WINDOW_S[0], centre + WINDOW_S[1], FRAME_STEP_S)
    wanted = wanted[(wanted >= t[0]) & (wanted <= t[-1])]
    picks = sorted({int(np.argmin(np.abs(t - w))) for w in wanted})
    tau_max = rig.robot.tau_max
    frames = _write_frames(rig.sim.model, [log.qpos[k] for k in picks], folder, prefix)
    return Replay(
        throw.name,
        group,
        record,
        t[picks],
        np.array(log.q)[picks],
        np.array(log.q_des)[picks],
        np.array(log.tau)[picks] / tau_max,
        [log.phase[k] for k in picks],
        frames,
    )


def _write_frames(model, qposes: list, folder: Path, prefix: str) -> list[str]:
    import mujoco
    from PIL import Image

    from catchmap.files import write_atomic
    from catchmap.sim.render import _renderer

    width, height = FRAME_SIZE
    data = mujoco.MjData(model)
    names = []
    with _renderer(model, width, height) as renderer:
        for k, qpos in enumerate(qposes):
            data.qpos[:] = qpos
            mujoco.mj_forward(model, data)
            views = []
            for camera in VIEWS:
                renderer.update_scene(data, camera=camera)
                views.append(renderer.render().copy())
            buffer = io.BytesIO()
            Image.fromarray(np.concatenate(views, axis=1)).save(buffer, "JPEG", quality=80)
            name = f"{prefix}-{k:03d}.jpg"
            write_atomic(folder / name, buffer.getvalue())
            names.append(name)
    return names
