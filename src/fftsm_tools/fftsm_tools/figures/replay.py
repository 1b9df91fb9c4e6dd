"""The motion of a run as an animation for its report (``replay.gif``, docs/reports.md).

Each frame draws the arm as the segments between its joints' origins in ``world`` (forward
kinematics of the bag's robot description at the state's joint positions and base pose) in
a 3D view, beside the error norm and the torque norm over the run with the frame's time
marked. The frames are spaced evenly in time; the base pose between two ``/base/odom``
samples is the latest one.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: The replay's frame rate and its most and fewest frames: a run longer than MAX_FRAMES / FPS s
#: plays faster than real time, one shorter than MIN_FRAMES / FPS s slower.
FPS = 20
MAX_FRAMES = 40
MIN_FRAMES = 20
ARM_COLOUR = '#004488'  # (no plot uses it: a check looks for it in the rendered page)

Array = NDArray[np.float64]


def joint_origins(urdf: str, joints: Sequence[str], q: Array, base_position: Array | None,
                  base_quaternion: Array | None) -> tuple[Array, list[tuple[int, int]]]:
    """The world positions of every joint origin (rows: states, joints: the model's order,
    the base first) and the segments (parent, child) between them."""
    import pinocchio as pin

    from fftsm_msgs_py.errors import InterfaceError
    from fftsm_msgs_py.free_flyer import free_flyer_model

    model = free_flyer_model(urdf)
    unknown = [name for name in joints if name not in list(model.names)[2:]]
    if unknown:
        raise InterfaceError(f'the robot description has no joints {unknown!r} (the states name '
                             'them)')
    data = model.createData()
    iq = [model.joints[model.getJointId(name)].idx_q for name in joints]
    x = pin.neutral(model)
    out = np.empty((q.shape[0], model.njoints - 1, 3))
    for k in range(q.shape[0]):
        if base_position is not None and base_quaternion is not None:
            x[:3], x[3:7] = base_position[k], base_quaternion[k]
        x[iq] = q[k]
        pin.forwardKinematics(model, data, x)
        for i in range(1, model.njoints):
            out[k, i - 1] = data.oMi[i].translation
    segments = [(int(model.parents[i]) - 1, i - 1) for i in range(2, model.njoints)]
    return out, segments


def _held(rows: Array | None) -> Array | None:
    """``rows`` with each NaN row replaced by the latest row before it that has values (the
    first known row before any)."""
    if rows is None:
        return None
    known = np.flatnonzero(np.isfinite(rows).all(axis=1))
    if known.size == 0:
        return None
    index = np.maximum.accumulate(np.where(np.isfinite(rows).all(axis=1),
                                           np.arange(len(rows)), 0))
    index[:known[0]] = known[0]
    return rows[index]


def write_replay(series: Mapping[str, Array], urdf: str, joints: Sequence[str], path: Path,
                 title: str = '') -> Path | None:
    """Write the replay of a run's ``series`` to ``path`` (GIF); None when the series has no
    states."""
    from fftsm_tools.figures.backend import pyplot

    t, q = np.asarray(series['t']), np.asarray(series['q'])
    good = np.flatnonzero(np.isfinite(q).all(axis=1))
    if good.size == 0:
        return None
    span = float(t[good[-1]] - t[good[0]])
    count = min(MAX_FRAMES, max(int(span * FPS) + 1, min(good.size, MIN_FRAMES)))
    frames = np.unique(np.searchsorted(t[good], np.linspace(t[good[0]], t[good[-1]], count)))
    rows = good[np.minimum(frames, good.size - 1)]
    base_p = _held(series.get('base_position'))
    base_q = _held(series.get('base_quaternion'))
    points, segments = joint_origins(urdf, joints, q[rows], None if base_p is None else
                                     base_p[rows], None if base_q is None else base_q[rows])
    e1 = np.asarray(series.get('e1', np.full_like(q, np.nan)))
    tau = np.asarray(series.get('tau', np.full_like(q, np.nan)))
    plt = pyplot()
    fig = plt.figure(figsize=(9.0, 4.5), dpi=80)
    view: Any = fig.add_subplot(1, 2, 1, projection='3d')
    error_axes = fig.add_subplot(2, 2, 2)
    torque_axes = fig.add_subplot(2, 2, 4, sharex=error_axes)
    error_axes.semilogy(t, np.linalg.norm(e1, axis=1), color='tab:red')
    error_axes.set_ylabel('||e1|| (rad)')
    torque_axes.semilogy(t, np.linalg.norm(tau, axis=1), color='tab:green')
    torque_axes.set_ylabel('||tau|| (N*m)')
    torque_axes.set_xlabel('t (s)')
    cursors = [a.axvline(t[rows[0]], color='k', lw=0.8) for a in (error_axes, torque_axes)]
    low, high = points.reshape(-1, 3).min(axis=0), points.reshape(-1, 3).max(axis=0)
    centre, half = (low + high) / 2, max(float((high - low).max()) / 2, 0.05) * 1.1
    view.set_xlim(centre[0] - half, centre[0] + half)
    view.set_ylim(centre[1] - half, centre[1] + half)
    view.set_zlim(centre[2] - half, centre[2] + half)
    view.set_xlabel('x (m)')
    view.set_ylabel('y (m)')
    view.set_zlabel('z (m)')
    arm = view.plot([], [], [], color=ARM_COLOUR, lw=3)[0]  # every segment, NaN between
    joints_dots = view.plot([], [], [], 'o', color='k', ms=3)[0]
    label = fig.suptitle('')
    # A fixed layout (what tight_layout gives these labels), not one measured by a draw.
    fig.subplots_adjust(left=0.0, right=0.98, bottom=0.11, top=0.92, wspace=0.4, hspace=0.15)
    moving = [arm, joints_dots, *cursors, label]
    ends = np.array(segments, dtype=np.intp).reshape(-1, 2)
    images = _blitted_frames(fig, moving, len(rows), lambda frame: _move(
        points[frame], ends, arm, joints_dots, cursors, label, float(t[rows[frame]]), title))
    plt.close(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(path, format='GIF', save_all=True, append_images=images[1:],
                   duration=int(1000 / FPS), loop=0)
    return path


def _move(p: Array, ends: NDArray[np.intp], arm: Any, joints_dots: Any,
          cursors: Sequence[Any], label: Any, t: float, title: str) -> None:
    """Put the arm (``ends``: the segments' (parent, child) rows of ``p``), the time cursors
    and the title at one frame's state."""
    path = np.full((ends.shape[0], 3, 3), np.nan)  # per segment: parent, child, a break
    path[:, 0], path[:, 1] = p[ends[:, 0]], p[ends[:, 1]]
    xyz = path.reshape(-1, 3)
    arm.set_data_3d(xyz[:, 0], xyz[:, 1], xyz[:, 2])
    joints_dots.set_data_3d(p[:, 0], p[:, 1], p[:, 2])
    for cursor in cursors:
        cursor.set_xdata([t] * 2)
    label.set_text(f'{title}  t = {t:.3f} s'.strip())


def _blitted_frames(fig: Any, moving: Sequence[Any], count: int,
                    move: Callable[[int], None]) -> list[Any]:
    """The ``count`` frames of ``fig`` as palette images: everything but the ``moving``
    artists drawn once, then per frame that background restored and only the moving artists
    drawn on it (blitting: the axes, ticks and curves are not laid out and drawn again). Every
    frame takes the first frame's palette (the colours are the same throughout)."""
    from PIL import Image

    for artist in moving:
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames: list[Any] = []
    for frame in range(count):
        move(frame)
        canvas.restore_region(background)
        for artist in moving:
            fig.draw_artist(artist)
        rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy(), 'RGB')
        if not frames:
            palette = rgb.quantize(256)
        frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    return frames
