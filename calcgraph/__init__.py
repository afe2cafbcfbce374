"""calcgraph: closed-form dynamic models of robotic mechanisms as reduced calculating graphs.

This package ties the layers together: :mod:`calcgraph.compiler` (mechanisms, the calculating graph, model
forming, pass infrastructure, evaluation), :mod:`calcgraph.passes` (the reductions) and :mod:`calcgraph.backends`
(printers). The command line is :mod:`calcgraph.cli`.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .api import build, load_pipeline, resolve_pipeline  # noqa: E402,F401

