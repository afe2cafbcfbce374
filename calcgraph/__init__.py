"""calcgraph: closed-form dynamic models of robotic mechanisms as reduced calculating graphs.

The library in a few calls (see README, "The library")::

    import calcgraph
    robot = calcgraph.load("examples/paper_6dof.toml")      # a mechanism (TOML or URDF)
    model = calcgraph.build(robot, "paper")                  # formed and reduced, every stage recorded
    print(calcgraph.report(model))                           # the stage table of `calcgraph build`
    arrays = calcgraph.evaluate(model, [0.1, -0.2, 0.3, 0.4, -0.5, 0.6])   # H, C, hG as arrays
    calcgraph.emit(model, ["c", "python"], "out/")          # code, as `calcgraph emit` writes it
    calcgraph.save(model, "paper.db")                        # the model's database
    again = calcgraph.open("paper.db")
    system = calcgraph.from_sympy({"f": (a + b*x)**3}, inputs=[x])   # any polynomial system
    reduced = calcgraph.build(system, "best")                      # (or a .poly file, README)

This package ties the layers together: :mod:`calcgraph.compiler` (mechanisms, the calculating graph, model
forming, pass infrastructure, evaluation), :mod:`calcgraph.passes` (the reductions) and :mod:`calcgraph.backends`
(printers). The command line is :mod:`calcgraph.cli`.
"""

from __future__ import annotations

__version__ = "0.1.0"

# the submodule calcgraph.emit (the emit subcommand) is loaded first, so that the function emit
# below is what the name calcgraph.emit stays bound to (a submodule loaded later would replace it)
from . import emit as _emit_command  # noqa: E402,F401
from .api import (BuildResult, build, emit, evaluate, load, load_pipeline, open, report,  # noqa: E402,F401
                  resolve_pipeline, save)
from .compiler.instruments import StageReport  # noqa: E402,F401
from .systems import from_sympy, load_system  # noqa: E402,F401

__all__ = ["BuildResult", "StageReport", "build", "emit", "evaluate", "from_sympy", "load", "load_pipeline",
           "load_system", "report", "resolve_pipeline", "save"]

