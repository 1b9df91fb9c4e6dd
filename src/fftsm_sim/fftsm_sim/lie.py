"""The free-flyer configuration's exponential step and its tangent map, compiled.

The plant's integrators step the configuration ``x = (p, quaternion [qx qy qz qw], q)`` by a
tangent vector ``dx = (rho, phi, dq)`` (base linear and angular part in the base frame, then
the one-DoF joints), in Pinocchio's conventions (docs/plant.md):

* :func:`integrate` is ``pin.integrate``: the base pose times the SE(3) exponential of
  ``(rho, phi)``, the joints ``q + dq``;
* :func:`dexp_inv` is ``pin.dDifference(model, x, integrate(x, dx), pin.ARG1)`` applied to a
  velocity: on the base, the inverse right Jacobian of SE(3) at ``(rho, phi)``, on the joints
  the identity.

They replace seven Pinocchio calls of about 1 us each per RK4 step (docs/performance.md); the
plant's kernels call them for every state of a batch. ``test_lie.py`` holds them to Pinocchio's
own functions. The series below are the Taylor expansions of the closed forms, used where
the closed forms lose digits to cancellation (``theta`` below :data:`SMALL_ANGLE`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fftsm_msgs_py.jit import kernel

#: Below this rotation angle (rad) the coefficients come from their Taylor series, to the
#: tenth power of theta: the first term left out is below 1e-17 of each coefficient there,
#: where the closed forms of ``d`` and ``e`` would already have lost digits to cancellation
#: (an RK4 stage's rotation is about 1e-4 rad).
SMALL_ANGLE = 0.25


@kernel
def _coefficients(theta: float) -> tuple[float, float, float, float, float, float]:
    r"""The angle functions of the SE(3) exponential and its Jacobians at ``theta``.

    .. math::
        a = \frac{1 - \cos\theta}{\theta^2},\;
        b = \frac{\theta - \sin\theta}{\theta^3},\;
        c = \frac{1}{\theta^2} - \frac{1 + \cos\theta}{2\theta\sin\theta},\;
        d = \frac{\theta^2 + 2\cos\theta - 2}{2\theta^4},\;
        e = \frac{2\theta - 3\sin\theta + \theta\cos\theta}{2\theta^5},\;
        h = \frac{\sin(\theta/2)}{\theta}
    """
    if theta < SMALL_ANGLE:
        u = theta * theta
        a = 1 / 2 + u * (-1 / 24 + u * (1 / 720 + u * (-1 / 40320 + u * (
            1 / 3628800 + u * (-1 / 479001600)))))
        b = 1 / 6 + u * (-1 / 120 + u * (1 / 5040 + u * (-1 / 362880 + u * (
            1 / 39916800 + u * (-1 / 6227020800)))))
        c = 1 / 12 + u * (1 / 720 + u * (1 / 30240 + u * (1 / 1209600 + u * (
            1 / 47900160 + u * (691 / 1307674368000)))))
        d = 1 / 24 + u * (-1 / 720 + u * (1 / 40320 + u * (-1 / 3628800 + u * (
            1 / 479001600 + u * (-1 / 87178291200)))))
        e = 1 / 120 + u * (-1 / 2520 + u * (1 / 120960 + u * (-1 / 9979200 + u * (
            1 / 1245404160 + u * (-1 / 217945728000)))))
        h = 1 / 2 + u * (-1 / 48 + u * (1 / 3840 + u * (-1 / 645120 + u * (
            1 / 185794560 + u * (-1 / 81749606400)))))
        return a, b, c, d, e, h
    s = math.sin(theta)
    co = math.cos(theta)
    t2 = theta * theta
    a = (1.0 - co) / t2
    b = (theta - s) / (t2 * theta)
    c = 1.0 / t2 - (1.0 + co) / (2.0 * theta * s)
    d = (t2 + 2.0 * co - 2.0) / (2.0 * t2 * t2)
    e = (2.0 * theta - 3.0 * s + theta * co) / (2.0 * t2 * t2 * theta)
    h = math.sin(0.5 * theta) / theta
    return a, b, c, d, e, h


@kernel
def _cross(ux: float, uy: float, uz: float, vx: float, vy: float, vz: float
           ) -> tuple[float, float, float]:
    """``u x v`` of two 3-vectors given by their components (scalars: no arrays to allocate
    in the kernels' inner steps)."""
    return uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx


@kernel
def _axis(dx: NDArray[np.float64]) -> tuple[float, float, float, float, float]:
    """The rotation vector ``phi = dx[3:6]`` as ``(axis, theta, k)`` with ``phi = k axis``.

    Below :data:`SMALL_ANGLE` the axis is ``phi`` itself (``k = 1``); above, the unit axis
    (``k = theta``), so that the kernels scale each term's coefficient by its power of
    ``theta`` instead of multiplying ``phi`` out: no intermediate overflows where a step's
    rotation is huge (a run blowing up), and the same terms either way."""
    fx, fy, fz = dx[3], dx[4], dx[5]
    theta = math.sqrt(fx * fx + fy * fy + fz * fz)
    if theta < SMALL_ANGLE:
        return fx, fy, fz, theta, 1.0
    return fx / theta, fy / theta, fz / theta, theta, theta


@kernel
def integrate(x: NDArray[np.float64], dx: NDArray[np.float64], out: NDArray[np.float64]
              ) -> None:
    r"""``out = x (+) dx``: ``pin.integrate`` of a free-flyer-rooted model of one-DoF joints.

    With ``phi`` of angle ``theta`` and the base pose ``(R0, p0)`` of ``x``:

    .. math::
        p_1 = p_0 + R_0 (I + a[\phi]_\times + b[\phi]_\times^2)\rho,\qquad
        q_1 = q_0 \otimes (h\,\phi,\ \cos\tfrac{\theta}{2}),\qquad
        q_{\mathrm{arm},1} = q_{\mathrm{arm},0} + dq

    (``a, b, h`` of :func:`_coefficients`), the quaternion normalised. ``out`` may be ``x``.
    """
    rx, ry, rz = dx[0], dx[1], dx[2]
    fx, fy, fz, theta, k = _axis(dx)
    a, b, _, _, _, h = _coefficients(theta)
    a, b, h = a * k, b * k * k, h * k  # (for the axis (fx, fy, fz) = phi / k)
    # t = V(phi) rho = rho + a phi x rho + b phi x (phi x rho)
    px, py, pz = _cross(fx, fy, fz, rx, ry, rz)
    ppx, ppy, ppz = _cross(fx, fy, fz, px, py, pz)
    t0 = rx + a * px + b * ppx
    t1 = ry + a * py + b * ppy
    t2 = rz + a * pz + b * ppz
    qx, qy, qz, qw = x[3], x[4], x[5], x[6]
    # R0 t by the quaternion: t + 2 qw (u x t) + 2 u x (u x t), u = (qx, qy, qz)
    cx, cy, cz = _cross(qx, qy, qz, t0, t1, t2)
    dx2, dy2, dz2 = _cross(qx, qy, qz, cx, cy, cz)
    wx = t0 + 2.0 * (qw * cx + dx2)
    wy = t1 + 2.0 * (qw * cy + dy2)
    wz = t2 + 2.0 * (qw * cz + dz2)
    # q1 = q0 (x) (h phi, cos(theta / 2)), Hamilton product, [x y z w]
    ex, ey, ez, ew = h * fx, h * fy, h * fz, math.cos(0.5 * theta)
    nw = qw * ew - qx * ex - qy * ey - qz * ez
    nx = qw * ex + qx * ew + qy * ez - qz * ey
    ny = qw * ey - qx * ez + qy * ew + qz * ex
    nz = qw * ez + qx * ey - qy * ex + qz * ew
    scale = 1.0 / math.sqrt(nx * nx + ny * ny + nz * nz + nw * nw)
    if nx * qx + ny * qy + nz * qz + nw * qw < 0.0:  # the hemisphere of q0, as Pinocchio keeps
        scale = -scale
    out[0] = x[0] + wx
    out[1] = x[1] + wy
    out[2] = x[2] + wz
    out[3] = nx * scale
    out[4] = ny * scale
    out[5] = nz * scale
    out[6] = nw * scale
    for j in range(7, x.shape[0]):
        out[j] = x[j] + dx[j - 1]


@kernel
def _jr3_inv(fx: float, fy: float, fz: float, half: float, c: float, ux: float, uy: float,
             uz: float) -> tuple[float, float, float]:
    r"""``J_r^{-1}(\phi) u = u + \tfrac12 \phi \times u + c\, \phi \times (\phi \times u)``,
    the inverse right Jacobian of SO(3) applied to ``u``, for ``phi = k f``: ``half = k / 2``
    and ``c`` already times ``k^2``."""
    px, py, pz = _cross(fx, fy, fz, ux, uy, uz)
    ppx, ppy, ppz = _cross(fx, fy, fz, px, py, pz)
    return ux + half * px + c * ppx, uy + half * py + c * ppy, uz + half * pz + c * ppz


@kernel
def dexp_inv(dx: NDArray[np.float64], vel: NDArray[np.float64], out: NDArray[np.float64]
             ) -> None:
    r"""``out = J vel`` with ``J = pin.dDifference(model, x, x (+) dx, pin.ARG1)``.

    On the base, ``J`` is the inverse right Jacobian of SE(3) at ``xi = (rho, phi)``:

    .. math::
        J_r^{-1}(\xi) = \begin{bmatrix} J_r^{-1}(\phi) & -J_r^{-1}(\phi) Q_r J_r^{-1}(\phi)
                        \\ 0 & J_r^{-1}(\phi) \end{bmatrix},\quad
        Q_r(\rho, \phi) = Q_l(-\rho, -\phi)

    with the left Jacobian's coupling block

    .. math::
        Q_l(\rho, \phi) = \tfrac12 \hat\rho + b(\hat\phi\hat\rho + \hat\rho\hat\phi
            + \hat\phi\hat\rho\hat\phi) + d(\hat\phi^2\hat\rho + \hat\rho\hat\phi^2
            - 3\hat\phi\hat\rho\hat\phi) + e(\hat\phi\hat\rho\hat\phi^2
            + \hat\phi^2\hat\rho\hat\phi)

    (``b, d, e`` of :func:`_coefficients`; the hats are cross-product matrices). On the
    joints ``J`` is the identity. ``out`` may not alias ``dx`` or ``vel``.

    A rotation of more than pi is first brought to its principal angle, as the logarithm in
    ``dDifference`` does: ``xi`` becomes ``log6(exp6(xi))`` (no step of a sane run turns the
    base that far in a millisecond, but a run that blows up does, and the Jacobian has poles
    at every turn of 2 pi).
    """
    fx, fy, fz, theta, k = _axis(dx)
    rho0, rho1, rho2 = dx[0], dx[1], dx[2]
    if theta > math.pi:
        # t = V(phi) rho, the translation of exp6(xi) (integrate's), then the principal
        # rotation vector phi' of the same rotation and rho' = V(phi')^-1 t.
        a, b, c, _, _, _ = _coefficients(theta)
        a, b = a * k, b * k * k
        px, py, pz = _cross(fx, fy, fz, rho0, rho1, rho2)
        ppx, ppy, ppz = _cross(fx, fy, fz, px, py, pz)
        t0, t1, t2 = rho0 + a * px + b * ppx, rho1 + a * py + b * ppy, rho2 + a * pz + b * ppz
        theta = theta % (2.0 * math.pi)  # (the axis is a unit vector here)
        if theta > math.pi:
            theta = 2.0 * math.pi - theta
            fx, fy, fz = -fx, -fy, -fz
        k = theta
        if theta < SMALL_ANGLE:
            fx, fy, fz, k = fx * theta, fy * theta, fz * theta, 1.0
        c = _coefficients(theta)[2]
        # V^-1(phi') = I - 1/2 phi'^ + c phi'^2: J_r^-1's form with the half negated.
        rho0, rho1, rho2 = _jr3_inv(fx, fy, fz, -0.5 * k, c * k * k, t0, t1, t2)
    _, b, c, d, e, _ = _coefficients(theta)
    # Each coefficient times the power of k of its term (phi = k axis).
    k2 = k * k
    half, c, b1, b2, d, e = 0.5 * k, c * k2, b * k, b * k2, d * k2, e * k2 * k
    # Angular part first: w = J_r^-1(phi) omega.
    wx, wy, wz = _jr3_inv(fx, fy, fz, half, c, vel[3], vel[4], vel[5])
    # Q_r w = Q_l(-rho, -phi) w, every product applied right to left to the vector w.
    mx, my, mz = -fx, -fy, -fz
    rx, ry, rz = -rho0, -rho1, -rho2
    f = _cross(mx, my, mz, wx, wy, wz)  # phi^ w
    ff = _cross(mx, my, mz, f[0], f[1], f[2])  # phi^2 w
    rw = _cross(rx, ry, rz, wx, wy, wz)  # rho^ w
    rf = _cross(rx, ry, rz, f[0], f[1], f[2])  # rho^ phi^ w
    rff = _cross(rx, ry, rz, ff[0], ff[1], ff[2])  # rho^ phi^2 w
    frw = _cross(mx, my, mz, rw[0], rw[1], rw[2])  # phi^ rho^ w
    ffrw = _cross(mx, my, mz, frw[0], frw[1], frw[2])  # phi^2 rho^ w
    frf = _cross(mx, my, mz, rf[0], rf[1], rf[2])  # phi^ rho^ phi^ w
    frff = _cross(mx, my, mz, rff[0], rff[1], rff[2])  # phi^ rho^ phi^2 w
    ffrf = _cross(mx, my, mz, frf[0], frf[1], frf[2])  # phi^2 rho^ phi^ w
    q0 = (0.5 * rw[0] + b1 * (frw[0] + rf[0]) + b2 * frf[0]
          + d * (ffrw[0] + rff[0] - 3.0 * frf[0]) + e * (frff[0] + ffrf[0]))
    q1 = (0.5 * rw[1] + b1 * (frw[1] + rf[1]) + b2 * frf[1]
          + d * (ffrw[1] + rff[1] - 3.0 * frf[1]) + e * (frff[1] + ffrf[1]))
    q2 = (0.5 * rw[2] + b1 * (frw[2] + rf[2]) + b2 * frf[2]
          + d * (ffrw[2] + rff[2] - 3.0 * frf[2]) + e * (frff[2] + ffrf[2]))
    # Linear part: J_r^-1(phi) (v - Q_r w).
    lx, ly, lz = _jr3_inv(fx, fy, fz, half, c, vel[0] - q0, vel[1] - q1, vel[2] - q2)
    out[0], out[1], out[2] = lx, ly, lz
    out[3], out[4], out[5] = wx, wy, wz
    for j in range(6, vel.shape[0]):
        out[j] = vel[j]
