"""Studies: many builds (mechanisms × pipelines × model forms), run as independent capped rows on
local processes or a Dask cluster, kept in a results database, shown as tables, plots and a report.

- :mod:`.spec`: the study file (TOML) and the rows it names;
- :mod:`.db`: the results database ``DIR/results.db`` (SQLite, schema in its docstring);
- :mod:`.executors`: where rows run (local processes, a Dask ``LocalCluster`` or a scheduler);
- :mod:`.run`: running a study, resuming it, progress;
- :mod:`.show`: the best rows and the Pareto front of cost against generation time;
- :mod:`.plot` and :mod:`.report`: pictures (matplotlib) and one self-contained HTML page;
- :mod:`.cli`: ``calcgraph study run|show|plot|report``.

Each row is built by :mod:`calcgraph.rows`, the capped runner that ``calcgraph compare`` uses too.
"""
