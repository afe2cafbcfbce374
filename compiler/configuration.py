"""Configurations as Pinocchio writes them, and back.

calcgraph gives every revolute joint one coordinate, its angle. Pinocchio gives a *continuous*
joint (URDF's revolute joint without limits, :attr:`compiler.mechanism.Joint.continuous`) two,
(cos θ, sin θ), and one velocity: its nq exceeds its nv by one per continuous joint (and by one
more for a floating base's unit quaternion, which both write alike). The joints are in the same
order (depth first, as ``pinocchio.buildModelFromUrdf`` numbers them), so the velocities,
accelerations and torques are the same arrays; only q differs.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .mechanism import FREE_FLYER_NQ, Mechanism


def pinocchio_nq(mech: Mechanism) -> int:
    """The length of Pinocchio's q for ``mech``."""
    return mech.nq + sum(jt.continuous for jt in mech.joints)


def _layout(mech: Mechanism) -> tuple[int, list[tuple[int, int, bool]]]:
    """(the free-flyer's coordinates, [(joint's index in q, in Pinocchio's q, continuous)])."""
    first = FREE_FLYER_NQ if mech.floating else 0
    out, at = [], first
    for i, jt in enumerate(mech.joints):
        out.append((first + i, at, jt.continuous))
        at += 2 if jt.continuous else 1
    return first, out


def from_pinocchio(mech: Mechanism, q_pin, where: str = "q") -> np.ndarray:
    """calcgraph's q (shape (..., nq)) from Pinocchio's (shape (..., nq_pinocchio)): a continuous
    joint's angle is atan2(sin θ, cos θ); a (cos, sin) pair of length 0 is an input error."""
    q_pin = np.asarray(q_pin, dtype=float)
    if q_pin.shape[-1:] != (pinocchio_nq(mech),):
        raise InputError(f"Pinocchio's q of this mechanism has {pinocchio_nq(mech)} entries, not "
                         f"{q_pin.shape[-1] if q_pin.ndim else 1}", file=where)
    first, layout = _layout(mech)
    out = np.empty(q_pin.shape[:-1] + (mech.nq,))
    out[..., :first] = q_pin[..., :first]
    for i, j, continuous in layout:
        if continuous:
            c, s = q_pin[..., j], q_pin[..., j + 1]
            if np.any((c == 0) & (s == 0)):
                raise InputError(f"joint '{mech.joints[i - first].name}': (cos θ, sin θ) = (0, 0) "
                                 "is no angle", file=where)
            out[..., i] = np.arctan2(s, c)
        else:
            out[..., i] = q_pin[..., j]
    return out


def to_pinocchio(mech: Mechanism, q) -> np.ndarray:
    """Pinocchio's q (shape (..., nq_pinocchio)) from calcgraph's (shape (..., nq))."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (mech.nq,):
        raise InputError(f"q of this mechanism has {mech.nq} entries, not {q.shape[-1] if q.ndim else 1}",
                         file="q")
    first, layout = _layout(mech)
    out = np.empty(q.shape[:-1] + (pinocchio_nq(mech),))
    out[..., :first] = q[..., :first]
    for i, j, continuous in layout:
        if continuous:
            out[..., j], out[..., j + 1] = np.cos(q[..., i]), np.sin(q[..., i])
        else:
            out[..., j] = q[..., i]
    return out
