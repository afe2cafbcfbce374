"""Budgets (compiler/budget.py): every pass that polls the budget stops at a valid, equivalent
graph and says so; the manager runs nothing after a spent budget and goes back to the cheapest
model seen; an uncaught overrun ends the run with exit 2 naming the pass and the budget."""

import resource
import subprocess
import sys

import pytest

from calcgraph.api import build, resolve_pipeline
from calcgraph.cli import main
from calcgraph.compiler import budget
from calcgraph.compiler.budget import Budget, BudgetExceeded, Meter, parse_memory
from calcgraph.compiler.errors import InputError
from calcgraph.compiler.instruments import Verify
from calcgraph.compiler.pipeline import PassManager, Pipeline, parse_pipeline, pipeline_text_from_toml
from graphs import assert_same_outputs, outputs_at, total


class PollMeter(Meter):
    """A meter whose time runs out at its ``after``-th poll: deterministic stopping points."""

    def __init__(self, after: int, budget_: Budget = Budget()):
        super().__init__(budget_)
        self.after = after
        self.polls = 0

    def poll(self) -> bool:
        if self.spent is None:
            self.polls += 1
            if self.polls > self.after:
                self.spent = BudgetExceeded("time", "test", f"{self.after} polls", self.where)
        return self.spent is not None


@pytest.fixture(scope="module")
def stages(paper_path):
    """The paper robot before each pass under test: (pass spec, graph before it)."""
    g0 = build(paper_path, 'zero-one,select{start="Q*,e*"}').graph
    g1 = build(paper_path, 'zero-one,select{start="Q*,e*"},expand').graph
    g2 = build(paper_path, 'zero-one,select{start="Q*,e*"},expand,trig,cse').graph
    g3 = build(paper_path, 'zero-one,select{start="Q*,e*"},expand,trig,cse,products').graph
    return {"expand": g0, "trig": g1, "factor": g2, "products": g2, "monomials": g3,
            "factor{effort=high}": g2}


@pytest.mark.parametrize("spec", ["expand", "trig", "factor", "products", "monomials", "factor{effort=high}"])
@pytest.mark.parametrize("after", [0, 1, 7, 60, 400])
def test_each_pass_stops_at_a_valid_equivalent_graph(stages, spec, after):
    g = stages[spec].copy()
    p = parse_pipeline(spec).items[0]
    verify = Verify(samples=6)
    verify.before_pass(p, g)
    meter = PollMeter(after)
    with budget.installed(meter):
        result = p.run(g)
    g.verify()
    verify.after_pass(p, g, result, 0.0)  # raises if an output moved
    if meter.spent is not None and after == 0:
        assert any(n.startswith("budget: stopped at the time budget") for n in result.notes), result.notes


def test_a_stop_keeps_the_work_done_so_far(stages):
    """Stopped half-way, factor has still formed some of the expressions; the count is below the
    expressions' own."""
    g = stages["factor"].copy()
    before = total(g)
    meter = PollMeter(100)
    with budget.installed(meter):
        result = parse_pipeline("factor").items[0].run(g)
    assert meter.spent is not None, "the pass polled fewer than 100 times: raise 'after'"
    assert any("budget: stopped" in n for n in result.notes)
    assert total(g) < before


def test_expand_keeps_within_the_term_budget(paper_path):
    g = build(paper_path, "zero-one").graph
    with budget.installed(Meter(Budget(terms=2000))):
        result = parse_pipeline("expand").items[0].run(g)
    assert any("term budget of 2000" in n for n in result.notes)
    assert sum(len(p) for p in g.analytic.values()) <= 2000
    g.verify()


def test_extraction_groups_stay_within_the_term_budget(stages):
    """The two-term divisors' pair table is quadratic in an expression's size: with a small term
    budget the big expressions go alone to monomial extraction, and the result stays equivalent."""
    from calcgraph.passes._system import batches, pairs

    g = stages["factor"].copy()
    before = outputs_at(g)
    with budget.installed(Meter(Budget(terms=50))):  # a 3-term expression alone has 3 pairs (60)
        groups = batches(g, 20_000, 1_500)
        assert all(big or sum(pairs(len(g.analytic[c])) for c in codes) <= 50 for codes, big in groups)
        assert any(big for _, big in groups) and any(not big for _, big in groups)
        parse_pipeline("factor{effort=fast}").items[0].run(g)
    assert_same_outputs(before, outputs_at(g))


def test_the_manager_runs_nothing_after_a_spent_budget_and_goes_back_to_the_cheapest(paper_path, monkeypatch):
    """expand makes the model far dearer; when products is stopped, the model goes back to what it
    was after zero-one, and monomials does not run."""
    import calcgraph.api as api_module

    counter = PollMeter(10**9)
    g = build(paper_path, "zero-one").graph
    with budget.installed(counter):
        parse_pipeline("expand{max-terms=400}").items[0].run(g)
    monkeypatch.setattr(api_module, "Meter", lambda b: PollMeter(counter.polls + 5, b))
    cheapest = build(paper_path, "zero-one")
    result = build(paper_path, "zero-one,expand{max-terms=400},products,monomials", verify=True)
    names = [s.name for s in result.report.stages]
    assert names[:4] == ["formed", "zero-one", "expand{max-terms=400}", "products"]
    assert names[4] == "(budget: back to after 'zero-one')" and len(names) == 5
    assert result.report.final == cheapest.report.final
    notes = "\n".join(result.report.notes)
    assert "not run: monomials" in notes and "went back to the cheapest model" in notes


def test_a_group_stops_between_rounds(paper_path, monkeypatch):
    import calcgraph.api as api_module

    monkeypatch.setattr(api_module, "Meter", lambda b: PollMeter(0, b))
    result = build(paper_path, "zero-one,repeat{times=3}(cse,expand,trig),cse")
    assert [s.name for s in result.report.stages][1:] == ["zero-one", "cse", "expand"]
    assert "not run: trig, cse" in "\n".join(result.report.notes)


def test_an_uncaught_overrun_exits_2_naming_the_pass_and_the_budget(paper_path, monkeypatch, capsys):
    from calcgraph.passes.expand import Expand

    def run_out(self, graph):
        raise MemoryError

    monkeypatch.setattr(Expand, "run", run_out)
    assert main(["build", str(paper_path), "--pipeline", "zero-one,expand", "--budget-memory", "1GB"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("calcgraph: error: pass 'expand' exceeded the memory budget (out of memory against "
                          "a limit of 1.00 GB)")
    assert "Traceback" not in err


def test_check_raises_where_no_valid_graph_could_be_kept():
    with budget.installed(PollMeter(0)):
        with pytest.raises(BudgetExceeded, match="exceeded the time budget"):
            budget.check()
        assert budget.spent()


def test_a_bad_order_stays_within_its_budget(paper_path):
    """``zero-one,expand,products`` on the paper robot took 5.8 GB and ended in a MemoryError; with
    a budget it stops, keeps the cheapest model seen and says so (exit 0), and the process stays
    small."""
    code = ("import resource, sys; from calcgraph.cli import main; "
            f"rc = main(['build', {str(paper_path)!r}, '--pipeline', 'zero-one,expand,products', "
            "'--budget-seconds', '2', '--budget-memory', '300MB']); "
            "print('peak', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(rc)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "budget: stopped at the" in out.stdout and "went back to the cheapest model" in out.stdout
    peak_kb = int(out.stdout.split("peak")[-1])
    assert peak_kb < 500 * 1024


# budgets as input ------------------------------------------------------------------------------


@pytest.mark.parametrize("text, n", [("2GB", 2 << 30), ("500 MB", 500 << 20), ("1.5g", 3 << 29), (1000, 1000)])
def test_parse_memory(text, n):
    assert parse_memory(text) == n


@pytest.mark.parametrize("text", ["", "2 parsecs", "-1GB", "0", True])
def test_parse_memory_refuses(text):
    with pytest.raises(InputError):
        parse_memory(text)


def test_a_pipeline_file_sets_its_budget():
    p = pipeline_text_from_toml('pipeline = "zero-one"\n[budget]\nseconds = 30\nmemory = "1GB"\nterms = 5000\n', "x.toml")
    assert p.budget == Budget(30.0, 1 << 30, 5000)
    manager = PassManager(p, budget=Budget(seconds=5))
    assert manager.budget == Budget(5.0, 1 << 30, 5000)


@pytest.mark.parametrize("table, key", [("seconds = -1", "seconds"), ("memory = 'lots'", "memory"),
                                        ("terms = 1.5", "terms"), ("minutes = 3", "minutes")])
def test_a_bad_budget_in_a_pipeline_file_names_its_key(table, key):
    with pytest.raises(InputError) as e:
        pipeline_text_from_toml(f'pipeline = "zero-one"\n[budget]\n{table}\n', "x.toml")
    assert e.value.key == key and e.value.file == "x.toml"


def named():
    from calcgraph.api import named_pipelines

    return sorted(named_pipelines())


@pytest.mark.parametrize("name", named())
def test_every_named_pipeline_has_a_budget(name):
    b = resolve_pipeline(name).budget
    assert b is not None and b.seconds and b.memory and b.memory <= 2 << 30


@pytest.mark.parametrize("option, value", [("--budget-seconds", "0"), ("--budget-seconds", "nan"),
                                           ("--budget-memory", "big"), ("--budget-terms", "0")])
def test_bad_budget_options_exit_2(paper_path, capsys, option, value):
    assert main(["build", str(paper_path), f"{option}={value}"]) == 2
    err = capsys.readouterr().err
    assert option in err and "Traceback" not in err


def test_pipeline_str_is_unchanged_by_a_budget():
    p = Pipeline(parse_pipeline("zero-one,cse").items, Budget(seconds=3))
    assert str(p) == "zero-one,cse"


def test_the_watchdog_stops_what_does_not_poll(monkeypatch):
    """Code that never polls (forming a model too large) is interrupted past the hard limits."""
    import time

    monkeypatch.setattr(budget, "resident_bytes", lambda: 10 << 30)
    with pytest.raises(BudgetExceeded, match="forming the model exceeded the memory budget"):
        with budget.watched(Meter(Budget(memory=1 << 30)), every=0.01):
            time.sleep(2)


@pytest.mark.parametrize("n, prismatic", [(2, 0.0), (4, 0.0)])
def test_the_scale_pipeline_gives_the_model(n, prismatic):
    from mechanisms import random_mechanism
    from reference import assert_matches_pinocchio

    mech = random_mechanism(7, n, prismatic=prismatic)
    result = build(mech, "scale", verify=True)
    assert_matches_pinocchio(result.graph, mech, samples=5)
    assert total(result.graph) <= total(build(mech, "zero-one").graph)
