"""Model forms: the paper's "method for model generation", the interface between the mechanism and
the calculating graph (section 2.1, Figure 2).

A *form* builds the starting calculating graph of one model of a mechanism. It knows no pass and no
printer: every pass, ``--verify``, the store and the report apply to the graph of every form. Each
form is registered once here, under its name, with the kinds of output it gives:

========== ======================================================= ============================
form       what its graph computes                                  outputs (inputs)
========== ======================================================= ============================
closed     H, the Christoffel symbols C and h^G of                  ``H_i_k``, ``C_i_k_l``,
           P = H q̈ + q̇ᵀ C q̇ + h^G (eqs. (1)-(6)), and B of eq.     ``hG_i``, ``B_i_j`` (q)
           (11) for loops and contacts (:mod:`.closed`, :mod:`.closing`)
tau        inverse dynamics τ(q, q̇, q̈) by the recursive            ``tau_i``, ``B_i_j`` (q, qd,
           Newton-Euler algorithm in link frames, + BΣ and B for     qdd; sigma for loops and
           loops and contacts (:mod:`.tau`, :mod:`.closing`)       contacts)
inertia    H(q) by composite rigid bodies in link frames (:mod:`.inertia`) ``H_i_k`` (q)
gravity    h^G(q) from the composite first moments (:mod:`.gravity`) ``hG_i`` (q)
coriolis   c = q̇ᵀ C q̇ and the Coriolis matrix Cmat(q, q̇)            ``c_i``, ``Cmat_i_k``
           (:mod:`.coriolis`)                                        (q, qd)
regressor  the joint torque regressor Y of τ = Y θ, θ the standard      ``Y_i_j`` (q, qd, qdd)
           inertial parameters (:mod:`.regressor`)
fd         forward dynamics q̈(q, q̇, τ) by the articulated-body       ``qdd_i`` (q, qd, tau)
           algorithm in link frames (:mod:`.fd`, :mod:`.articulated`)
fd-crba    the same from H (composite rigid bodies), c + h^G and H's  ``qdd_i`` (q, qd, tau)
           tree-sparse LTDL factorisation (:mod:`.fd`, :mod:`.joint_space`)
minv       H⁻¹(q) from H and its LTDL factorisation (:mod:`.minv`)     ``Minv_i_k`` (q)
========== ======================================================= ============================

A form may declare arrays of its outputs whose entries are listed rather than named by index:
``meta["arrays"]`` (name → {"shape": [...], "entries": [output code or null, row-major]}), read by
:func:`compiler.evaluate.declared_arrays`; ``eval`` prints them and the code targets fill them (the
regressor declares Y and Yb, a choice of Y's columns, for ``NAME_regressor`` and
``NAME_base_regressor``).

Forward dynamics is a form whose graph takes τ as an input (:attr:`~compiler.graph.Func.TORQUE`)
and gives q̈, with reciprocals (:attr:`~compiler.graph.Func.RECIPROCAL`) for its pivots; derivatives
for optimal control are *transformations*, functions from a form's graph to a new graph (∂τ/∂q, ∂τ/∂q̇, ...), registered
beside the forms with the kinds of output they give. Neither needs a change here.
"""

from __future__ import annotations

from .registry import DEFAULT_FORM, FORMS, Form, Former, form_model, form_of, get_form, register, register_form  # noqa: F401

from . import closed, tau, inertia, gravity, coriolis, regressor, closed_links, fd, minv, constrained  # noqa: E402,F401,I001  (they register themselves, in this order)
from . import transformations  # noqa: E402,F401,I001  (the derivatives of the forms above, registered after them)
