"""Where the rows of a study run. Rows are independent tasks; each runs in a capped process of its
own (:func:`calcgraph.rows.run_capped`), wherever that process is started:

- ``local`` (the default): ``--jobs`` capped processes at a time on this machine;
- ``dask``: a Dask ``LocalCluster`` of ``--jobs`` single-threaded worker processes;
- ``dask://HOST:PORT``: an existing Dask cluster, through its scheduler.

A Dask task only starts the capped process and waits for it, so a row that runs out of memory
never takes a worker down with it; a worker lost for another reason makes its row an error row
(``lost``), and the other rows go on.
"""

from __future__ import annotations

import os
from typing import Any, Callable, Mapping, Sequence

from calcgraph.compiler.errors import InputError

from .. import rows as capped

Job = tuple[str, Mapping[str, Any], capped.Limits]
OnDone = Callable[[str, dict[str, Any]], None]


class LocalExecutor:
    """Capped row processes on this machine, ``workers`` at a time."""

    def __init__(self, workers: int = 0):
        self.workers = workers or os.cpu_count() or 1
        self.name = f"local ({self.workers} at a time)"

    def run(self, jobs: Sequence[Job], on_done: OnDone) -> None:
        capped.run_local(jobs, self.workers, on_done)

    def close(self) -> None:
        pass


class DaskExecutor:
    """Rows as Dask tasks: on a new ``LocalCluster`` of ``workers`` processes (address None) or on
    the cluster whose scheduler is at ``address`` (``tcp://HOST:PORT``)."""

    def __init__(self, address: str | None = None, workers: int = 0, connect_timeout: float = 10.0):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise InputError("needs Dask: pip install 'calcgraph[study]'", file="--executor") from None
        self.cluster = None
        if address is None:
            n = workers or os.cpu_count() or 1
            self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=50)
            self.client = Client(self.cluster)
            self.name = f"dask LocalCluster ({n} workers)"
        else:
            try:
                self.client = Client(address, timeout=connect_timeout)
            except (OSError, TimeoutError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {address}: {exc}",
                                 file="--executor") from None
            self.name = f"dask {address}"

    def run(self, jobs: Sequence[Job], on_done: OnDone) -> None:
        from dask.distributed import as_completed

        futures = {self.client.submit(capped.run_capped, job, limits, key=f"calcgraph-row-{key}",
                                      pure=False, retries=0): key for key, job, limits in jobs}
        try:
            for fut in as_completed(list(futures)):
                key = futures[fut]
                try:
                    row = fut.result()
                except Exception as exc:  # the task itself failed: its worker was lost, ...
                    row = {"status": "error", "error_kind": "lost",
                           "error": f"the Dask task failed: {type(exc).__name__}: {exc}"}
                on_done(key, row)
        except BaseException:
            self.client.cancel(list(futures), force=True)
            raise

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def make_executor(spec: str, workers: int = 0, connect_timeout: float = 10.0) -> LocalExecutor | DaskExecutor:
    """The executor named on the command line: ``local``, ``dask`` or ``dask://HOST:PORT``."""
    if spec == "local":
        return LocalExecutor(workers)
    if spec == "dask":
        return DaskExecutor(None, workers)
    if spec.startswith("dask://"):
        hostport = spec[len("dask://"):]
        host, sep, port = hostport.rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise InputError(f"expected dask://HOST:PORT, got {spec!r}", file="--executor")
        return DaskExecutor(f"tcp://{hostport}", connect_timeout=connect_timeout)
    raise InputError(f"expected local, dask or dask://HOST:PORT, got {spec!r}", file="--executor")
