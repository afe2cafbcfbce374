"""calcgraph: closed-form dynamic models of robotic mechanisms as reduced calculating graphs.

The library, one call per step (README, "The library"):

    load(path)                     the mechanism of a TOML or URDF file (or of a bundled
                                   example: load("paper_6dof"))
    build(mech, pipeline)          formed and reduced: a BuildResult, with .graph, .pipeline,
                                   .report (every stage), .form and .name
    report(result)                 the stage table that `calcgraph build` prints
    evaluate(model, q)             the outputs as numpy arrays: H, C, hG, ...
    emit(model, targets, dir)      the code: file name -> text, or the files written into dir
    save(model, path), open(path)  the model's database, and the model back with how it was made
    resolve_pipeline(text)         a pipeline from its name (paper, best, ...), file or spec
    from_pinocchio_q(mech, q)      calcgraph's q from Pinocchio's (continuous joints as cos, sin),
    to_pinocchio_q(mech, q)        and back
    from_sympy(outputs, inputs)    a polynomial system's starting model (load reads a .poly file)

For example::

    import calcgraph
    model = calcgraph.build(calcgraph.load("paper_6dof"), "paper")
    print(calcgraph.report(model))
    arrays = calcgraph.evaluate(model, [0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    calcgraph.save(model, "paper.db")

Every bad input is a calcgraph.compiler.errors.InputError whose message names the file, element
and key. The layers: calcgraph.compiler (mechanisms, the calculating graph, forming, pipelines,
evaluation, the store), calcgraph.passes (the reductions), calcgraph.backends (the printers);
the command line is calcgraph.cli.
"""

from __future__ import annotations

__version__ = "0.1.0"

# the submodule calcgraph.emit (the emit subcommand) is loaded first, so that the function emit
# below is what the name calcgraph.emit stays bound to (a submodule loaded later would replace it)
from . import emit as _emit_command  # noqa: E402,F401

del _emit_command
from .api import (BuildResult, build, emit, evaluate, from_pinocchio_q, load, load_pipeline,  # noqa: E402,F401
                  open, report, resolve_pipeline, save, to_pinocchio_q)
from .compiler.instruments import StageReport  # noqa: E402,F401
from .systems import from_sympy  # noqa: E402,F401

__all__ = ["build", "emit", "evaluate", "from_pinocchio_q", "from_sympy", "load", "report", "resolve_pipeline",
           "save", "to_pinocchio_q"]  # not open: a star import would hide the builtin; calcgraph.open is there all the same
