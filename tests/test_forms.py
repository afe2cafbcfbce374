"""The model forms (compiler.forms): every form against Pinocchio at random states (rnea, crba,
computeGeneralizedGravity, computeCoriolisMatrix, nonLinearEffects) and against the closed form,
for the paper robot, random chains and trees with prismatic joints, the UR5, the Panda and the
Solo 12; the registry, the new inputs in the text form and the store, and the passes on the new
forms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from calcgraph.api import build
from calcgraph.compiler import store
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.evaluate import Evaluator, model_arrays
from calcgraph.compiler.forms import FORMS, form_model, form_of, get_form
from calcgraph.compiler.graph import Func
from calcgraph.compiler.instruments import Invariants, Verify, random_inputs
from calcgraph.compiler.loading import load_mechanism
from calcgraph.compiler.pipeline import PassManager, parse_pipeline
from calcgraph.compiler.textio import dump_graph, parse_graph
from calcgraph.passes.zero_one import ZeroOne
from mechanisms import random_mechanism
from reference import random_states, robots

ROOT = Path(__file__).resolve().parent.parent
RECURSIVE = ("tau", "inertia", "gravity", "coriolis")


ROBOTS = robots()


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    mech, ref = ROBOTS[request.param]()
    graphs = {}
    for form in RECURSIVE:
        g = form_model(mech, form)
        ZeroOne().run(g)
        g.verify()
        graphs[form] = g
    return request.param, mech, ref, graphs


def _states(n, samples=6, seed=3):
    return random_states(n, samples, seed)


def test_every_form_matches_pinocchio(robot):
    name, mech, ref, graphs = robot
    Q, V, A = _states(mech.n)
    tau = model_arrays(graphs["tau"], Q, qd=V, qdd=A)["tau"]
    H = model_arrays(graphs["inertia"], Q)["H"]
    hG = model_arrays(graphs["gravity"], Q)["hG"]
    cor = model_arrays(graphs["coriolis"], Q, qd=V)
    for t in range(len(Q)):
        q, v, a = Q[t], V[t], A[t]
        msg = f"{name} at q={q}"
        np.testing.assert_allclose(tau[t], ref.rnea(q, v, a), rtol=0, atol=1e-8, err_msg="rnea, " + msg)
        np.testing.assert_allclose(H[t], ref.H(q), rtol=0, atol=1e-9, err_msg="crba, " + msg)
        np.testing.assert_allclose(hG[t], ref.hG(q), rtol=0, atol=1e-8, err_msg="gravity, " + msg)
        np.testing.assert_allclose(cor["Cmat"][t], ref.coriolis_matrix(q, v), rtol=0, atol=1e-8,
                                   err_msg="computeCoriolisMatrix, " + msg)
        np.testing.assert_allclose(cor["c"][t] + hG[t], ref.nle(q, v), rtol=0, atol=1e-8,
                                   err_msg="nonLinearEffects, " + msg)


def test_the_coriolis_matrix_is_the_christoffel_one(robot):
    """Cmat q̇ = c, and Ḣ − 2 Cmat is skew-symmetric (Ḣ by central differences along q̇)."""
    name, mech, ref, graphs = robot
    Q, V, _ = _states(mech.n, samples=3)
    cor = model_arrays(graphs["coriolis"], Q, qd=V)
    np.testing.assert_allclose(np.einsum("nik,nk->ni", cor["Cmat"], V), cor["c"], atol=1e-9)
    h = 1e-6
    Hp = model_arrays(graphs["inertia"], Q + h * V)["H"]
    Hm = model_arrays(graphs["inertia"], Q - h * V)["H"]
    S = (Hp - Hm) / (2 * h) - 2 * cor["Cmat"]
    np.testing.assert_allclose(S, -S.transpose(0, 2, 1), atol=1e-5)


@pytest.mark.parametrize("name", ["paper", "prismatic-chain", "tree"])
def test_recursive_forms_agree_with_the_closed_form(name):
    mech, _ = ROBOTS[name]()
    closed = model_arrays(form_model(mech, "closed"), _states(mech.n)[0])
    Q, V, A = _states(mech.n)
    P = (np.einsum("nik,nk->ni", closed["H"], A) + np.einsum("nikl,nk,nl->ni", closed["C"], V, V) + closed["hG"])
    np.testing.assert_allclose(model_arrays(form_model(mech, "tau"), Q, qd=V, qdd=A)["tau"], P, atol=1e-9)
    np.testing.assert_allclose(model_arrays(form_model(mech, "inertia"), Q)["H"], closed["H"], atol=1e-10)
    np.testing.assert_allclose(model_arrays(form_model(mech, "gravity"), Q)["hG"], closed["hG"], atol=1e-9)
    cor = model_arrays(form_model(mech, "coriolis"), Q, qd=V)
    np.testing.assert_allclose(cor["Cmat"], np.einsum("nikl,nl->nik", closed["C"], V), atol=1e-9)


def test_tau_of_a_closed_chain_adds_b_sigma():
    mech = load_mechanism(ROOT / "examples" / "locomotion_8dof.toml")
    graph = form_model(mech, "tau")
    assert graph.inputs(Func.REACTION) == [f"sigma_{j}" for j in range(1, 7)]
    Q, V, A = _states(mech.n, samples=4)
    S = np.random.default_rng(5).normal(0, 50, (4, 6))
    closed = model_arrays(form_model(mech, "closed"), Q)
    P = (np.einsum("nik,nk->ni", closed["H"], A) + np.einsum("nikl,nk,nl->ni", closed["C"], V, V) + closed["hG"]
         + np.einsum("nij,nj->ni", closed["B"], S))
    np.testing.assert_allclose(model_arrays(graph, Q, qd=V, qdd=A, sigma=S)["tau"], P, atol=1e-9)


def with_contact(mech):
    """``mech`` with its last link on the world by a point contact: what ``fd-constrained`` solves."""
    import attrs

    from calcgraph.compiler.mechanism import WORLD, LoopClosure

    eye = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    return attrs.evolve(mech, loops=(LoopClosure(mech.n - 1, WORLD, (0, 0, 0), eye, (0, 0, 0), eye, "3d"),))


def mechanism_for(form: str, mech):
    """The mechanism a form takes: ``mech``, with a contact for the form that needs one."""
    return with_contact(mech) if form == "fd-constrained" else mech


def test_the_registry_names_each_form_and_its_outputs():
    assert list(FORMS) == ["closed", "tau", "inertia", "gravity", "coriolis", "regressor", "closed-links", "fd",
                           "fd-crba", "minv", "fd-constrained", "tau-derivatives", "gravity-derivatives",
                           "inertia-derivatives", "coriolis-derivatives", "fd-derivatives", "fd-crba-derivatives",
                           "fd-implicit-derivatives"]
    for name, form in FORMS.items():
        mech = mechanism_for(name, random_mechanism(2, 3))
        graph = form.form(mech)
        assert form_of(graph) == name == graph.meta["form"]
        kinds = {code.rsplit("_", 1)[0].rstrip("_0123456789") for code in graph.outputs}
        if form.base is None:
            kinds = {k.split("_")[0] for k in kinds}
        assert kinds == set(form.outputs(mech)), name  # a transformation's: dtau_dq, ...
    with pytest.raises(InputError, match="unknown form 'newton'"):
        get_form("newton")


def test_inputs_of_each_form():
    mech = random_mechanism(4, 3)
    kinds = {f: Evaluator(form_model(mechanism_for(f, mech), f)).kinds for f in FORMS}
    assert kinds["closed"] == kinds["closed-links"] == kinds["inertia"] == kinds["gravity"] == [Func.COORDINATE]
    assert kinds["tau"] == [Func.COORDINATE, Func.VELOCITY, Func.ACCELERATION]
    assert kinds["coriolis"] == [Func.COORDINATE, Func.VELOCITY]
    assert kinds["fd"] == kinds["fd-crba"] == kinds["fd-constrained"] == [Func.COORDINATE, Func.VELOCITY, Func.TORQUE]
    assert kinds["minv"] == [Func.COORDINATE]
    with pytest.raises(InputError, match="needs qdd"):
        Evaluator(form_model(mech, "tau")).values(np.zeros(3), qd=np.zeros(3))
    with pytest.raises(InputError, match="qd has 2 entries"):
        Evaluator(form_model(mech, "coriolis")).values(np.zeros(3), qd=np.zeros(2))


def test_only_coordinates_are_angles():
    graph = form_model(random_mechanism(4, 2), "tau")
    from calcgraph.compiler.errors import GraphError

    with pytest.raises(GraphError, match="only coordinates are angles"):
        graph.add_trig(Func.SIN, "qd_1", "S_qd")


@pytest.mark.parametrize("form", ["tau", "coriolis"])
def test_velocities_survive_the_text_form_and_the_store(form, tmp_path):
    graph = form_model(random_mechanism(6, 3, prismatic=0.5), form)
    ZeroOne().run(graph)
    text = dump_graph(graph)
    assert "qd_1 = velocity(1)" in text and ("qdd_3 = acceleration(3)" in text) == (form == "tau")
    back = parse_graph(text)
    store.save(graph, tmp_path / "m.db")
    stored = store.load(tmp_path / "m.db")
    assert stored.meta["form"] == form
    states = random_inputs(graph, 5, seed=2)
    want = Evaluator(graph).outputs_at(**states)
    for other in (back, stored):
        other.verify()
        got = Evaluator(other).outputs_at(**states)
        for code in graph.outputs:
            np.testing.assert_allclose(got[code], want[code], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("form", RECURSIVE + ("closed-links",))
def test_passes_keep_every_output_of_every_form(form):
    """The Verify instrument (random q, q̇, q̈) around every pass of the paper pipeline."""
    mech = random_mechanism(8, 3, prismatic=0.4, rotated=True)
    graph = form_model(mech, form)
    spec = "zero-one,expand,trig,cse,factor{effort=fast}"
    verify = Verify(samples=8)
    PassManager(parse_pipeline(spec), [Invariants(), verify]).run(graph)
    assert set(verify._before) == set(graph.outputs)  # it compared every output after the last pass


def test_a_stored_model_keeps_its_form(tmp_path):
    mech = random_mechanism(9, 3)
    result = build(mech, "zero-one", form="gravity")
    store.save(result.graph, tmp_path / "g.db")
    assert form_of(build(tmp_path / "g.db").graph) == "gravity"
    with pytest.raises(InputError, match="of the form 'gravity', not 'tau'"):
        build(tmp_path / "g.db", form="tau")


@pytest.mark.parametrize("form", RECURSIVE + ("closed-links",))
def test_symbols_stay_parameters_of_every_form(form):
    """A symbol (here one mass used for two links, and one length) is one parameter without a
    value; given the numbers back, the model equals the numeric one."""
    import attrs

    from calcgraph.compiler.mechanism import Symbol

    mech = random_mechanism(23, 3, prismatic=0.3)  # revolute, prismatic, revolute
    m, l = Symbol("m_link"), Symbol("l_arm")
    joints = list(mech.joints)
    joints[0] = attrs.evolve(joints[0], mass=m)
    joints[2] = attrs.evolve(joints[2], mass=m, to_joint=(l, *joints[2].to_joint[1:]))
    symbolic = attrs.evolve(mech, joints=tuple(joints))
    numeric = attrs.evolve(mech, joints=tuple(attrs.evolve(j, mass=mech.joints[0].mass) if i in (0, 2) else j
                                              for i, j in enumerate(mech.joints)))
    graph = form_model(symbolic, form)
    ZeroOne().run(graph)
    assert graph["m_link"].value is None and graph["l_arm"].value is None
    assert "m_1" not in graph and "m_3" not in graph
    values = {"m_link": float(mech.joints[0].mass), "l_arm": float(mech.joints[2].to_joint[0])}
    states = random_inputs(graph, 4, seed=1)
    got = Evaluator(graph, values).outputs_at(**states)
    want = Evaluator(form_model(numeric, form)).outputs_at(**states)
    for code in graph.outputs:
        np.testing.assert_allclose(got[code], want[code], rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("form, name", [(f, "paper") for f in RECURSIVE]
                         + [(f, r) for f in ("tau", "inertia", "gravity") for r in ("ur5", "solo12")])
def test_the_recursive_pipeline_is_the_default_and_keeps_every_output(form, name):
    """build --form F without --pipeline runs ``recursive``, every pass checked by Verify; the
    reduced model still matches Pinocchio."""
    mech, ref = ROBOTS[name]()
    result = build(mech, form=form, verify=True)
    assert str(result.pipeline).startswith("zero-one,cse,select")
    assert result.report.final.total <= result.report.stages[2].count.total
    Q, V, A = _states(mech.n, samples=3)
    out = model_arrays(result.graph, Q, qd=V, qdd=A)
    for t in range(3):
        want = {"tau": ("tau", ref.rnea(Q[t], V[t], A[t])), "inertia": ("H", ref.H(Q[t])),
                "gravity": ("hG", ref.hG(Q[t])), "coriolis": ("Cmat", ref.coriolis_matrix(Q[t], V[t]))}[form]
        np.testing.assert_allclose(out[want[0]][t], want[1], atol=1e-9)


def test_the_closed_form_keeps_zero_one_as_its_default():
    assert str(build(random_mechanism(3, 2)).pipeline) == "zero-one"


def test_an_axisymmetric_leaf_needs_no_sine_of_its_angle():
    """The paper robot's link 6 has its CoM on its axis y and J_xx = J_zz: every recursive form
    writes it in its frame at q_6 = 0, so sin q_6 and cos q_6 drop out (as they do from the
    closed form); a symbol in its inertia keeps the frame turning (nothing is known about it)."""
    import attrs

    from calcgraph.compiler.mechanism import Symbol

    mech, _ = ROBOTS["paper"]()
    for form in RECURSIVE:
        graph = form_model(mech, form)
        ZeroOne().run(graph)
        assert "SQ_6" not in graph and "CQ_6" not in graph, form
        assert "SQ_5" in graph, form
    joints = list(mech.joints)
    joints[5] = attrs.evolve(joints[5], mass=Symbol("m_tool"))
    graph = form_model(attrs.evolve(mech, joints=tuple(joints)), "tau")
    ZeroOne().run(graph)
    assert "SQ_6" in graph


def _link(name, from_parent, to_joint, mass, inertia, **extra):
    return {"name": name, "axis": [0, 0, 1], "from_parent": from_parent, "to_joint": to_joint,
            "mass": mass, "inertia": inertia, **extra}


def test_the_planar_two_link_arm_reads_as_the_textbook_writes_it():
    """A horizontal RR arm (l1 = 1, c1 = 0.5, c2 = 0.4, m1 = 2, m2 = 1, I1 = 0.1, I2 = 0.05): τ after
    zero-one is 11 mult / 8 add, read line by line (τ_2 = (I2 + m2 c2²) α_2 + m2 l1 c2 (cos q2 q̈1
    + sin q2 q̇1²)), and equals the textbook's closed form."""
    from calcgraph.compiler.mechanism import mechanism_from_dict

    joints = [_link("a", [0, 0, 0], [-0.5, 0, 0], 2, [0.01, 0.1, 0.1], parent="base"),
              _link("b", [0.5, 0, 0], [-0.4, 0, 0], 1, [0.01, 0.05, 0.05])]
    result = build(mechanism_from_dict({"name": "rr", "joint": joints}), "zero-one", form="tau")
    assert str(result.report.final) == "11 mult / 8 add / 1 sin / 1 cos"
    text = dump_graph(result.graph, live_only=True)
    for line in ("n_2_3 = 0.21*dw_2_3 + 0.4*a_2_2", "a_2_2 = CQ_2*qdd_1 - SQ_2*ap_2_1", "ap_2_1 = U_1_1_1",
                 "U_1_1_1 = -wq_1_3", "tau_2 = n_2_3", "tau_1 = N_1_3 + np_2_3", "N_1_3 = 0.6*qdd_1"):
        assert line in text, line
    Q, V, A = _states(2, samples=5)
    tau = model_arrays(result.graph, Q, qd=V, qdd=A)["tau"]
    c, s = np.cos(Q[:, 1]), np.sin(Q[:, 1])
    h11, h12, h22 = 1.81 + 0.8 * c, 0.21 + 0.4 * c, 0.21
    t1 = h11 * A[:, 0] + h12 * A[:, 1] - 0.4 * s * (2 * V[:, 0] * V[:, 1] + V[:, 1] ** 2)
    t2 = h12 * A[:, 0] + h22 * A[:, 1] + 0.4 * s * V[:, 0] ** 2
    np.testing.assert_allclose(tau, np.stack([t1, t2], axis=1), atol=1e-12)
