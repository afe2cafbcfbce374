"""README's figures keep their word: every count README quotes that takes seconds to recompute is
recomputed here and compared with README's text (its tables and the sentences that quote a
count), every model behind such a count is compared with Pinocchio, and the tables that take
longer are compared with the stored output of the bench that prints them
(``benches/bench_pipelines.py --json docs/pipelines.json``, ``benches/bench_scale.py --json
docs/scale.json``, ``benches/bench_guards.py --json docs/guards.json``). When a change moves a
count, this fails and names README's place."""

from __future__ import annotations

import json
import re
import shlex
import sys
from pathlib import Path

import numpy as np
import pytest

from builds import ROOT, built, mechanism, mechanism_path
from calcgraph.api import resolve_pipeline
from calcgraph.cli import main
from calcgraph.compiler.evaluate import model_arrays
from calcgraph.compiler.graph import VarType
from calcgraph.compiler.mechanism import inertia_code, mass_code
from reference import PinocchioReference, PinocchioUrdfReference, random_states

sys.path.insert(0, str(ROOT / "benches"))
import bench_guards  # noqa: E402
import bench_pipelines  # noqa: E402
import bench_scale  # noqa: E402

README = (ROOT / "README.md").read_text(encoding="utf-8")
PAPER, UR5, SOLO = "examples/paper_6dof.toml", "tests/fixtures/ur5.urdf", "tests/fixtures/solo12.urdf"
PANDA, LOCOMOTION = "tests/fixtures/panda_arm.urdf", "examples/locomotion_8dof.toml"
XARM = "erd:xarm_description/urdf/xarm7.urdf"
STORED = json.loads((ROOT / "docs" / "pipelines.json").read_text())
"""The rows of README's "Robots" table, as benches/bench_pipelines.py --json kept them."""


def key(name, pipeline=None, form=None, symbolic=None, variant=None):
    return name, pipeline, form, symbolic, variant


def hoisted(name: str) -> str:
    """``NAME+hoist`` of bench_symbolic.py: the named pipeline with hoist after its last trig."""
    items = str(resolve_pipeline(name)).split(",")
    last = max(i for i, p in enumerate(items) if p.startswith("trig"))
    return ",".join(items[:last + 1] + ["hoist"] + items[last + 1:])


QUOTED = [key(PAPER, p) for p in ("paper", "best", "large", "auto")] + [
    key(UR5, p) for p in ("paper", "best", "auto")] + [key(SOLO, p) for p in ("paper", "best")] + [
    key(PAPER, p, variant="generic") for p in ("paper", "best")] + [
    key(PAPER, p, symbolic="inertial") for p in ("best", hoisted("paper"))] + [
    key(PAPER, p, "closed-links") for p in ("paper", "best")] + [
    key(UR5, "best", "closed-links"), key(PANDA, None, "closed-links")] + [
    key(m, None, f) for m in (PAPER, UR5, PANDA, XARM) for f in ("tau", "inertia", "gravity")] + [
    key(m, None, "regressor") for m in (PAPER, UR5, PANDA)]
"""Every model whose count this module checks: each is compared with Pinocchio below."""


def model(*args, **kw):
    k = key(*args, **kw)
    assert k in QUOTED, f"{k} is checked against README but not against Pinocchio: add it to QUOTED"
    if mechanism_path(k[0]) is None:
        pytest.skip(f"example-robot-data's {k[0][4:]} is not installed")
    return built(*k)


def final(*args, **kw) -> tuple[int, ...]:
    f = model(*args, **kw).report.final
    return f.mult, f.add, f.sin, f.cos


# ---------------------------------------------------------------------------------- README's text
def numbers(text: str) -> tuple[int, ...]:
    """The first run of counts in ``text``: ``**82** / 55 / 4 / 4`` → (82, 55, 4, 4), ``1,297 / 974``
    → (1297, 974), ``42/32/4/4`` → (42, 32, 4, 4)."""
    m = re.search(r"\d[\d,]*(?:\s*/\s*\d[\d,]*)+", text.replace("**", ""))
    assert m, f"no counts in {text!r}"
    return tuple(int(x.replace(",", "")) for x in m.group().split("/"))


def table_lines(header: str, which: int | None = None) -> list[str]:
    """The lines of the rows of README's table whose header line starts with ``header`` (the
    only one, or the ``which``-th of them)."""
    lines = README.splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith(header)]
    if which is None:
        assert len(starts) == 1, f"README has {len(starts)} tables whose header starts {header!r}"
    starts = starts[which or 0:]
    rows = []
    for line in lines[starts[0] + 2:]:
        if not line.startswith("|"):
            break
        rows.append(line)
    return rows


def table(header: str, which: int | None = None) -> list[list[str]]:
    """The rows of :func:`table_lines`, as their cells (stripped)."""
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in table_lines(header, which)]


def row(rows: list[list[str]], *first: str) -> list[str]:
    """The row whose first cells are ``first``."""
    found = [r for r in rows if tuple(r[:len(first)]) == first]
    assert len(found) == 1, f"README's table has {len(found)} rows {first}"
    return found[0]


def says(pattern: str) -> re.Match:
    """README's sentence matching ``pattern`` (a regular expression; whitespace matches any run of
    spaces and line breaks)."""
    m = re.search(re.sub(r"\\? ", r"\\s+", pattern), README)
    assert m, f"README no longer says /{pattern}/: update this test with README"
    return m


def stored(path: str, pipeline: str) -> dict:
    (found,) = [r for r in STORED if r["path"] == path and r["name"] == pipeline]
    return found


def counts_of(c: dict) -> tuple[int, ...]:
    return c["mult"], c["add"], c["sin"], c["cos"]


# ------------------------------------------------------------------------------------ the figures
def test_the_first_screen_table():
    rows = table("| the paper's 6-DOF robot, all of H, C and h^G |")
    for pipeline in ("paper", "best"):
        cells = next(r for r in rows if r[0].startswith(f"calcgraph, `--pipeline {pipeline}`"))
        assert numbers(" / ".join(cells[1:])) == final(PAPER, pipeline), pipeline
    casadi = next(r for r in rows if r[0].startswith("CasADi"))  # the generic tools' run
    generic = next(r for r in table("| mechanism, outputs |") if r[0] == "paper 6-DOF, 153")
    assert numbers(" / ".join(casadi[1:3])) == numbers(generic[1])


def test_the_first_screen_panda_functions():
    m = says(r"`panda_model` \(H, C, h\^G: ([\d,]+) mult / ([\d,]+) add, from closed-links\), "
             r"`panda_tau` \((\d+) / (\d+), from tau\)")
    assert numbers(f"{m[1]} / {m[2]}") == final(PANDA, None, "closed-links")[:2]
    assert numbers(f"{m[3]} / {m[4]}") == final(PANDA, None, "tau")[:2]


def _without_seconds(line: str) -> list[str]:
    return [t for t in line.split() if not re.fullmatch(r"\d+\.\d+", t)]


def _shown(command: str) -> list[str]:
    """The lines README shows under ``$ COMMAND``, up to the next command or the block's end."""
    return README.split(f"$ {command}\n", 1)[1].split("```", 1)[0].split("\n$ ", 1)[0].splitlines()


@pytest.mark.parametrize("command", [c for c in re.findall(r"^\$ (calcgraph build [^\n]*)", README, re.M)
                                     if "--budget" not in c and any(x.startswith("stage ") for x in _shown(c))])
def test_the_build_outputs_readme_shows(command, capsys):
    """Each ``$ calcgraph build …`` that README shows with its stage rows (the counts, the
    subgraph and per-parameter-set columns, the notes) prints that, but for the seconds (a run
    under a time budget is left out: where it stops depends on the machine)."""
    shown = _shown(command)
    argv = shlex.split(command)[1:]
    argv[1] = str(ROOT / argv[1])
    assert main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    assert [_without_seconds(x) for x in printed] == [_without_seconds(x) for x in shown]


def test_the_navigation_readme_shows(tmp_path, capsys):
    """``calcgraph query`` on the saved paper model prints what "Navigating the model" shows."""
    save = "calcgraph build examples/paper_6dof.toml --pipeline paper --save paper.db"
    assert f"$ {save}\n$ calcgraph query paper.db " in README
    argv = shlex.split(save)[1:]
    argv[1], argv[-1] = str(ROOT / argv[1]), str(tmp_path / "paper.db")
    assert main(argv) == 0
    commands = re.findall(r"^\$ (calcgraph query paper\.db [^\n]*)", README, re.M)
    assert len(commands) == 3
    for command in commands:
        capsys.readouterr()
        argv = shlex.split(command)[1:]
        argv[1] = str(tmp_path / "paper.db")
        assert main(argv) == 0
        assert capsys.readouterr().out.splitlines() == _shown(command), command


def test_the_stage_table_of_the_paper_robot():
    """The calcgraph columns of the Table II comparison: each row names its stages of the paper
    pipeline in order (every stage once), with the subgraph's count where it says so, and the
    last row ``best``'s final count."""
    stages = model(PAPER, "paper").report.stages
    rows = table("| the paper's row (Table II) |")
    at = 0
    for cells in rows:
        got = [c.replace("**", "") for c in cells[4:8]]
        if cells[3].startswith("`--pipeline best`"):
            assert numbers(" / ".join(got)) == final(PAPER, "best")
            continue
        names = re.findall(r"`([^`]+)`", cells[3])
        mine = []
        for name in names:
            assert stages[at].name == name, (cells[3], stages[at].name)
            mine.append(stages[at])
            at += 1
        sub = "subgraph" in cells[3]
        counts = [s.subgraph if sub else s.count for s in mine]
        want = [" → ".join(str(getattr(c, k)) for c in counts) if len(names) > 1 else str(getattr(counts[0], k))
                for k in ("mult", "add")]
        want += ["", ""] if sub else [str(counts[-1].sin), str(counts[-1].cos)]
        assert got == want, cells[3]
    assert at == len(stages)


def test_the_robots_table_is_the_stored_bench_run():
    """README's "Robots" table is what ``bench_pipelines.py --rows docs/pipelines.json`` prints,
    and the stored rows that take seconds have today's counts."""
    rows = table_lines("| mechanism | pipeline | formed | zero-one (starting graph) |")
    assert rows == [bench_pipelines.line(r) for r in STORED]
    for r in STORED:
        if r["path"] in (PANDA, LOCOMOTION):
            continue  # 6-40 s each: the bench's
        result = model(r["path"], r["name"])
        st = result.report.stages
        now = [s.as_dict() for s in (st[0].count, st[1].count, result.report.final)]
        assert [counts_of(r[k]) for k in ("formed", "zero_one", "final")] == [counts_of(c) for c in now], r["path"]


def test_the_locomotion_table_is_the_stored_bench_run():
    rows = table("| | mult | add | (mult + add) final / starting |")
    paper, best = stored(LOCOMOTION, "paper"), stored(LOCOMOTION, "best")
    z = paper["zero_one"]
    assert numbers(" / ".join(row(rows, "calcgraph: formed")[1:3])) == counts_of(paper["formed"])[:2]
    assert numbers(" / ".join(row(rows, "calcgraph: starting graph (`zero-one`)")[1:3])) == (z["mult"], z["add"])
    for r, label in ((paper, "calcgraph: final, `--pipeline paper`"), (best, "calcgraph: final, `--pipeline best`")):
        cells = row(rows, label)
        f = r["final"]
        assert numbers(" / ".join(cells[1:3])) == (f["mult"], f["add"]) and (f["sin"], f["cos"]) == (8, 8)
        assert cells[3] == f"{100 * (f['mult'] + f['add']) / (z['mult'] + z['add']):.1f} %"
    says(r"8 sin and 8 cos in every calcgraph row")


def test_the_generic_tools_table():
    """calcgraph's side of the CasADi comparison: the paper robot's counts recomputed, the Panda's
    from the stored bench run, and the ratio of each row."""
    labels = {"paper 6-DOF": PAPER, "Panda": PANDA}
    for cells in table("| mechanism, outputs | CasADi mult / add (s) |"):
        m = re.fullmatch(r"([\d,]+) / ([\d,]+) \((\w+), [\d.]+\)", cells[2])
        path, pipeline = labels[cells[0].split(",")[0]], m[3]
        mine = (int(m[1]), int(m[2]))
        if path == PANDA:
            assert mine == counts_of(stored(path, pipeline)["final"])[:2]
        else:
            assert mine == final(path, pipeline)[:2]
        casadi = numbers(cells[1])
        assert cells[3] == f"{sum(mine) / sum(casadi):.2g}", cells
    m = says(r"(\d+) / (\d+) for the paper robot \(calcgraph's final model is ([\d.]+) of it\) and (\d+) / (\d+) "
             r"for the Panda \(([\d.]+) of it")
    for (a, b, ratio), mine in (((m[1], m[2], m[3]), final(PAPER, "large")[:2]),
                                ((m[4], m[5], m[6]), counts_of(stored(PANDA, "large")["final"])[:2])):
        assert ratio == f"{sum(mine) / (int(a) + int(b)):.2f}".rstrip("0").rstrip("."), (a, b, ratio)


def test_the_symbolic_table():
    """The rows of the symbolic counts that take seconds (the others are benches/bench_symbolic.py's;
    the Panda's numeric row is the stored bench run's)."""
    rows = table("| mechanism | parameters | pipeline | symbols kept |")
    cases = {("paper 6-DOF", "numeric (Table I)", "`paper`"): key(PAPER, "paper"),
             ("paper 6-DOF", "numeric (Table I)", "`best`"): key(PAPER, "best"),
             ("paper 6-DOF", "numeric, generic numbers", "`paper`"): key(PAPER, "paper", variant="generic"),
             ("paper 6-DOF", "numeric, generic numbers", "`best`"): key(PAPER, "best", variant="generic"),
             ("paper 6-DOF", "`--symbolic` (23)", "`paper+hoist`"): key(PAPER, hoisted("paper"), symbolic="inertial"),
             ("paper 6-DOF", "`--symbolic` (23)", "`best`"): key(PAPER, "best", symbolic="inertial"),
             ("UR5 (URDF)", "numeric", "`best`"): key(UR5, "best")}
    for first, k in cases.items():
        cells = row(rows, *first)
        result = model(*k)
        graph = result.graph
        kept = sum(1 for v in graph.variables() if v.type == VarType.PARAMETER and v.value is None)
        assert cells[3] == str(kept), first
        assert numbers(cells[4]) == final(*k), first
        once = result.report.stages[-1].per_parameter_set
        assert (numbers(cells[5]) if cells[5] else None) == (None if once is None else (once.mult, once.add)), first
    panda = row(rows, "Panda arm (URDF)", "numeric", "`large`")
    assert numbers(panda[4]) == counts_of(stored(PANDA, "large")["final"])


def test_the_deviations_quote_the_symbolic_table():
    m = says(r"costs (\d+) / (\d+) per configuration after `hoist` under `best`\s+\((\d+) / (\d+) under "
             r"`paper\+hoist`\), ([\d.]+)× the numeric (\d+) / (\d+)")
    sym, paper_hoist, numeric = (final(PAPER, "best", symbolic="inertial"),
                                 final(PAPER, hoisted("paper"), symbolic="inertial"), final(PAPER, "best"))
    assert (int(m[1]), int(m[2]), int(m[3]), int(m[4]), int(m[6]), int(m[7])) == sym[:2] + paper_hoist[:2] + numeric[:2]
    assert m[5] == f"{sym[0] / numeric[0]:.2f}"
    m = says(r"with generic numbers the numeric model costs (\d+) / (\d+)")
    assert (int(m[1]), int(m[2])) == final(PAPER, "best", variant="generic")[:2]


def test_the_forms_table():
    """τ, H and h^G of each robot under the recursive forms' default pipeline (Talos, 32 joints,
    is benches/bench_forms.py's)."""
    robots = {"paper 6-DOF": PAPER, "UR5": UR5, "Panda": PANDA, "xArm 7": XARM}
    rows = table("| robot | n | τ (`tau`) mult / add / sin / cos |")
    for label, path in robots.items():
        cells = row(rows, label)
        if mechanism_path(path) is None:
            continue
        assert cells[1] == str(mechanism(path).n)
        assert [numbers(c) for c in cells[2:5]] == [final(path, None, f) for f in ("tau", "inertia", "gravity")], label


def test_the_regressor_table():
    rows = table("| robot | formed | `zero-one` | `recursive` (the default) |")
    for label, path in {"paper 6-DOF": PAPER, "UR5": UR5, "Panda": PANDA}.items():
        st = model(path, None, "regressor").report.stages
        want = [(s.count.mult, s.count.add) for s in (st[0], st[1], st[-1])]
        assert [numbers(c) for c in row(rows, label)[1:4]] == want, label
    for cells in table("| robot | function | calcgraph ns | Pinocchio ns |"):
        path = {"paper 6-DOF": PAPER, "UR5": UR5, "Panda": PANDA}.get(cells[0])
        if path and cells[1].startswith("`NAME_regressor`"):
            assert numbers(cells[7]) == final(path, None, "regressor"), cells[0]


def test_the_sentences_that_quote_a_count():
    m = says(r"On the paper robot it ends where `best` does, ([\d /]+) in [\d.]+ s, against `paper`'s ([\d /]+) \(")
    assert numbers(m[1]) == final(PAPER, "auto") == final(PAPER, "best") and numbers(m[2]) == final(PAPER, "paper")[:2]
    m = says(r"On the UR5 ([\d /]+), as `best`")
    assert numbers(m[1]) == final(UR5, "auto") == final(UR5, "best")
    m = says(r"the paper robot's h\^G ends at (\d+) mult / (\d+) add / (\d+) sin / (\d+) cos, its H at\s+(\d+) / (\d+)\)")
    assert numbers(" / ".join(m.groups()[:4])) == final(PAPER, None, "gravity")
    assert numbers(f"{m[5]} / {m[6]}") == final(PAPER, None, "inertia")[:2]
    m = says(r"\(the paper robot's H: (\d+) / (\d+) against `best`'s whole model of (\d+) / (\d+)\)")
    assert (int(m[1]), int(m[2]), int(m[3]), int(m[4])) == final(PAPER, None, "inertia")[:2] + final(PAPER, "best")[:2]
    m = says(r"paper robot ([\d /]+) with `best` \((\d+) / (\d+) with `paper`\), UR5 ([\d /]+) with `best`")
    assert numbers(m[1]) == final(PAPER, "best", "closed-links")
    assert (int(m[2]), int(m[3])) == final(PAPER, "paper", "closed-links")[:2]
    assert numbers(m[4]) == final(UR5, "best", "closed-links")
    m = says(r"The paper robot's model, `--pipeline best` \((\d+) mult / (\d+) add / (\d+) sin / (\d+) cos\)")
    assert numbers(" / ".join(m.groups())) == final(PAPER, "best")
    m = says(r"With `--pipeline paper` \((\d+) mult / (\d+) add\)")
    assert (int(m[1]), int(m[2])) == final(PAPER, "paper")[:2]


def test_the_papers_literal_sequence():
    """README's spec of the paper's own algorithms (products and monomials with
    ``algorithm=paper``) and the count it quotes for it."""
    m = says(r"paper robot, `(zero-one,[^`]+)`\s+ends at (\d+) mult / (\d+) add, against (\d+) / (\d+) for `paper`")
    result = built(PAPER, m[1])
    assert (result.report.final.mult, result.report.final.add) == (int(m[2]), int(m[3]))
    assert (int(m[4]), int(m[5])) == final(PAPER, "paper")[:2]
    check_pinocchio(result, PAPER, "closed")


def test_the_scale_table_is_the_stored_bench_run():
    """README's "Scale" table is docs/scale.json as benches/bench_scale.py --rows prints it (the
    pipeline cell without the form that ``scale`` names itself, the notes left out)."""
    rows = table("| robot (DOF) | pipeline | final mult / add | time | peak RSS |", which=0)
    printed = bench_scale.markdown(json.loads((ROOT / "docs" / "scale.json").read_text())).splitlines()[2:]
    want = []
    for line in printed:
        cells = [c.strip() for c in line.strip().strip("|").split("|")][:11]
        cells[1] = cells[1].replace(" (--form closed-links)", "")
        want.append(cells)
    assert rows == want


def test_the_held_out_guards_table_is_the_stored_bench_run():
    """README's table of the guards on held-out robots is what ``bench_guards.py --rows
    docs/guards.json`` prints, and its sentences quote it."""
    rows = table_lines("| robot (DOF) | pipeline (form) | final mult / add / sin / cos | vs zero-one,cse |")
    stored_rows = json.loads((ROOT / "docs" / "guards.json").read_text())
    assert rows == bench_guards.lines(stored_rows)
    arm = {r["pipeline"]: r["final"] for r in stored_rows if r["robot"] == "arm-1" and r["form"] == "closed-links"}
    m = says(r"the model ends 15 % cheaper \((\d+) / (\d+) against (\d+) / (\d+)\)")
    assert (int(m[1]), int(m[2]), int(m[3]), int(m[4])) == (arm["scale, unguarded"]["mult"], arm["scale, unguarded"]["add"],
                                                            arm["scale"]["mult"], arm["scale"]["add"])


# ------------------------------------------------------------------------ each model and Pinocchio
def _file_values(mech) -> dict[str, float]:
    """The symbols of ``--symbolic`` given the file's own numbers."""
    out = {}
    for i, jt in enumerate(mech.joints, start=1):
        out[mass_code(i)] = float(jt.mass)
        for k in range(3):
            for l in range(3):
                out[inertia_code(i, k, l)] = float(jt.inertia[k][l])
    return out


def check_pinocchio(result, path: str, form: str, values=None, samples: int = 5) -> None:
    """The model against Pinocchio at random states: H, C and h^G of the closed forms (Pinocchio's
    own URDF parser for a URDF), τ, H, h^G or the regressor of the recursive forms."""
    mech = result.mechanism if values is None else mechanism(path)
    ref = PinocchioUrdfReference(mechanism_path(path), mech) if path.endswith(".urdf") else PinocchioReference(mech)
    Q, V, A = random_states(mech.n, samples, seed=21)
    got = model_arrays(result.graph, Q, values, qd=V, qdd=A)
    for t in range(samples):
        q, v, a = Q[t], V[t], A[t]
        want = {"tau": {"tau": lambda: ref.rnea(q, v, a)}, "inertia": {"H": lambda: ref.H(q)},
                "gravity": {"hG": lambda: ref.hG(q)}, "regressor": {"Y": lambda: ref.torque_regressor(q, v, a)}
                }.get(form, {"H": lambda: ref.H(q), "C": lambda: ref.C(q), "hG": lambda: ref.hG(q)})
        for name, reference in want.items():
            w = reference()
            np.testing.assert_allclose(got[name][t], w, rtol=0, atol=1e-9 * max(1.0, float(np.abs(w).max())),
                                       err_msg=f"{path} {form} {name} at q={q}")


def _id(k) -> str:
    names = {hoisted("paper"): "paper+hoist"}
    return "-".join(names.get(x, Path(x).stem) for x in k if x)


@pytest.mark.parametrize("k", QUOTED, ids=_id)
def test_every_quoted_model_matches_pinocchio(k):
    result = model(*k)
    result.graph.verify()
    values = _file_values(mechanism(k[0])) if k[3] else None
    check_pinocchio(result, k[0], k[2] or "closed", values)
