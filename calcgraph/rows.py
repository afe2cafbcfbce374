"""Build rows in capped processes: the one runner behind ``calcgraph compare`` and ``calcgraph study``.

A *row* is one build: a mechanism, a pipeline spec and a model form. Each row runs in a process of
its own (``python -m calcgraph.rows``, the job as JSON on stdin, the row as JSON on a pipe of its
own) under a memory cap and a timeout:

- the memory cap is the row process's resident memory. The child sets ``RLIMIT_AS`` to the cap
  plus the address space it had reserved but not touched when it started (so an allocation past
  the cap fails with ``MemoryError`` inside the row, which reports it), and the parent watches the
  resident size in ``/proc`` and kills the process if it passes the cap anyway (memory that a
  C library allocates and aborts on, a fork, ...);
- the timeout is the row process's wall time, start-up included; past it the parent kills the
  process group.

Whatever happens to the child, the caller gets a row: ``status`` is ``"ok"`` or ``"error"``, and an
error row says why (``error_kind``: ``raised``, ``memory``, ``timeout``, ``died``, ``verify``) in
``error``. So a row that dies never takes the others, or a table of finished rows, with it.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import attrs

from calcgraph.compiler.budget import MAX_BYTES
from calcgraph.compiler.budget import parse_seconds as budget_seconds
from calcgraph.compiler.errors import InputError

_UNITS = {"b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
          "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40, "k": 2**10, "m": 2**20, "g": 2**30}
_SIZE = re.compile(r"^\s*(\d+(?:\.\d*)?|\.\d+)\s*([A-Za-z]+)\s*$")

DEFAULT_MEMORY = 2 * 10**9
"""The default memory cap of a row: 2 GB (two rows at once stay under the team's 4 GB)."""
DEFAULT_SECONDS = 600.0
"""The default time cap of a row: 10 minutes."""


def parse_size(text: object, where: str = "--memory", key: str | None = None) -> int:
    """Bytes from ``"2GB"``, ``"512MB"``, ``"1.5GiB"`` (k/m/g alone are binary, as ``ulimit``), at
    most :data:`calcgraph.compiler.budget.MAX_BYTES`."""
    m = _SIZE.match(str(text)) if isinstance(text, str) else None
    if m is None or m.group(2).lower() not in _UNITS:
        raise InputError(f"expected a size with a unit such as 2GB or 512MB, got {text!r}"[:160], file=where, key=key)
    value = Fraction(m.group(1)) * _UNITS[m.group(2).lower()]
    if value < 1:
        raise InputError(f"a memory cap must be positive, got {text!r}", file=where, key=key)
    if value > MAX_BYTES:
        raise InputError(f"a memory cap of {text[:20]}{'...' if len(text) > 20 else ''} is more than any "
                         "machine has (at most 1 EiB, 2**60 bytes)", file=where, key=key)
    return int(value)


def parse_seconds(value: object, where: str = "--timeout", key: str | None = None) -> float:
    """A positive, finite number of seconds (:func:`calcgraph.compiler.budget.parse_seconds`)."""
    return budget_seconds(value, where, key)


MAX_WORKERS = 1024
"""The most worker processes ``--jobs`` may ask for."""


def check_workers(jobs: int, where: str = "--jobs") -> int:
    """A number of worker processes: 0 (one per core) to :data:`MAX_WORKERS`."""
    if not 0 <= jobs <= MAX_WORKERS:
        raise InputError(f"expected a number of workers from 0 (one per core) to {MAX_WORKERS}, got "
                         f"{str(jobs)[:20]}", file=where)
    return jobs


def format_size(n: float) -> str:
    for unit, size in (("GB", 10**9), ("MB", 10**6), ("kB", 10**3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


@attrs.frozen
class Limits:
    """What one row may use: resident memory in bytes and wall time in seconds."""

    memory: int = DEFAULT_MEMORY
    seconds: float = DEFAULT_SECONDS

    def as_dict(self) -> dict[str, float]:
        return {"memory": self.memory, "seconds": self.seconds}


# ------------------------------------------------------------------------------------------------
# the row itself (runs in the child)


def _mechanism_source(source: Mapping[str, Any], tmp: Path) -> Any:
    """What ``build`` takes, from a job's mechanism: a path, a file's text (written to ``tmp`` under
    its own name, so that a job carries everything a remote worker needs), or a random mechanism."""
    if "random" in source:
        from calcgraph.compiler.random_mechanisms import random_mechanism_from_spec

        return random_mechanism_from_spec(source["random"])
    if "text" in source:
        path = tmp / Path(source["file"]).name
        path.write_text(source["text"], encoding="utf-8")
        return path
    return source["path"]


def run_row(job: Mapping[str, Any]) -> dict[str, Any]:
    """Build one row in this process: ``job`` has ``mechanism`` (``{"path"}``, ``{"text", "file"}``
    or ``{"random": {...}}``, each with an optional ``base``), ``pipeline`` (a spec), ``form``,
    ``verify``, ``budget`` (``{"seconds", "memory"}``, optional), ``symbolic`` (optional, as
    ``build`` takes it) and ``max_input`` (optional: the input limit in bytes,
    :mod:`calcgraph.compiler.files`).
    Returns the row's stages, final count and build seconds; raises what the build raises."""
    from calcgraph import __version__
    from calcgraph.api import build
    from calcgraph.compiler.budget import Budget
    from calcgraph.compiler.files import input_limit

    form = job.get("form")  # None: the default form, or a stored model's own
    with tempfile.TemporaryDirectory(prefix="calcgraph-row-") as tmp, input_limit(job.get("max_input")):
        source = _mechanism_source(job["mechanism"], Path(tmp))
        limits = job.get("budget")  # the row's budget (compiler.budget), below its caps
        budget = None if limits is None else Budget(limits.get("seconds"), limits.get("memory"))
        extra = {"symbolic": job["symbolic"]} if job.get("symbolic") else {}
        if job["mechanism"].get("base"):
            extra["base"] = job["mechanism"]["base"]
        if job["mechanism"].get("constraints"):
            extra["constraints"] = job["mechanism"]["constraints"]
        result = build(source, job["pipeline"], form=form, verify=bool(job.get("verify")), budget=budget,
                       **extra)
    form = str(result.graph.meta.get("form", "closed"))
    final = result.report.final
    return {"status": "ok", "mechanism": result.name, "spec": str(result.pipeline), "form": form,
            "stages": [s.as_dict() for s in result.report.stages],
            "final": final.as_dict(), "seconds": round(result.report.seconds, 6),
            "verify": "passed" if job.get("verify") else "off", "version": __version__}


def _vm(pid: int | str = "self") -> dict[str, int]:
    """VmSize, VmRSS, VmHWM of a process in bytes (empty where /proc is not there)."""
    out: dict[str, int] = {}
    try:
        with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith(("VmSize:", "VmRSS:", "VmHWM:")):
                    key, value = line.split(":", 1)
                    out[key] = int(value.split()[0]) * 1024
    except OSError:
        pass
    return out


def _error(kind: str, message: str) -> dict[str, Any]:
    return {"status": "error", "error_kind": kind, "error": message}


def _is_out_of_memory(exc: BaseException) -> bool:
    import errno

    return isinstance(exc, MemoryError) or (isinstance(exc, OSError) and exc.errno == errno.ENOMEM)


def _child_main() -> int:
    """``python -m calcgraph.rows RESULT_FD MEMORY``: read a job on stdin, build it under the memory
    cap, write the row as JSON to RESULT_FD."""
    import gc
    import resource
    import traceback

    fd, memory = int(sys.argv[1]), int(sys.argv[2])
    job = json.loads(sys.stdin.read())
    os.dup2(2, 1)  # anything printed goes to stderr; the row has its own pipe
    import calcgraph.api  # noqa: F401  everything a row needs is loaded before the cap is set
    import calcgraph.compiler.random_mechanisms  # noqa: F401
    from calcgraph.compiler.errors import CalcgraphError, VerificationError
    from calcgraph.compiler.pipeline import registered_passes

    registered_passes()
    vm = _vm()
    if vm and memory > 0:
        untouched = max(vm.get("VmSize", 0) - vm.get("VmRSS", 0), 0)
        try:
            resource.setrlimit(resource.RLIMIT_AS, (memory + untouched, resource.RLIM_INFINITY))
        except (ValueError, OSError):
            pass
    try:
        row = run_row(job)
    except BaseException as exc:  # a row that raises is an error row, whatever it raised
        gc.collect()
        resource.setrlimit(resource.RLIMIT_AS, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
        if _is_out_of_memory(exc):
            row = _error("memory", f"ran out of memory: over the cap of {format_size(memory)}")
        elif isinstance(exc, VerificationError):
            row = {**_error("verify", str(exc)), "verify": "failed"}
        elif isinstance(exc, CalcgraphError):
            row = _error("raised", str(exc))
        else:  # the traceback's last frame says where
            tb = traceback.extract_tb(exc.__traceback__)
            at = f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})" if tb else ""
            row = _error("raised", f"{type(exc).__name__}: {exc}{at}")
    row["peak_memory"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        json.dump(row, out)
    return 0


# ------------------------------------------------------------------------------------------------
# the parent side


_POLL = 0.05


def run_capped(job: Mapping[str, Any], limits: Limits = Limits(),
               stop: threading.Event | None = None) -> dict[str, Any]:
    """Run ``job`` (see :func:`run_row`) in a process of its own under ``limits`` and return its
    row. Never raises for what the row does: a row that raises, runs out of memory, runs over its
    time or dies is an error row. ``wall`` is the row process's wall time and ``peak_memory`` its
    peak resident memory in bytes. Setting ``stop`` kills the row (an ``interrupted`` error row)."""
    read_fd, write_fd = os.pipe()
    t0 = time.monotonic()
    env = dict(os.environ)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core per row; threads only reserve memory
    env.setdefault("OMP_NUM_THREADS", "1")
    with tempfile.TemporaryFile() as err:
        try:
            proc = subprocess.Popen(
                [sys.executable, "-m", "calcgraph.rows", str(write_fd), str(limits.memory)],
                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err, pass_fds=(write_fd,),
                start_new_session=True, env=env)
        finally:
            os.close(write_fd)
        chunks: list[bytes] = []
        reader = threading.Thread(target=_drain, args=(read_fd, chunks), daemon=True)
        reader.start()
        killed: dict[str, Any] | None = None
        peak = 0
        try:
            assert proc.stdin is not None
            try:
                proc.stdin.write(json.dumps(dict(job)).encode())
                proc.stdin.close()
            except BrokenPipeError:
                pass
            while proc.poll() is None:
                vm = _vm(proc.pid)
                peak = max(peak, vm.get("VmHWM", 0), vm.get("VmRSS", 0))
                elapsed = time.monotonic() - t0
                if vm.get("VmRSS", 0) > limits.memory:
                    killed = _error("memory", f"killed: resident memory {format_size(vm['VmRSS'])} "
                                              f"over the cap of {format_size(limits.memory)}")
                elif elapsed > limits.seconds:
                    killed = _error("timeout", f"killed: over the time cap of {limits.seconds:g} s")
                elif stop is not None and stop.is_set():
                    killed = _error("interrupted", "killed: the run was interrupted")
                if killed:
                    _kill(proc)
                    break
                time.sleep(_POLL)
        except BaseException:  # the caller was interrupted: take the row process with us
            _kill(proc)
            raise
        finally:
            proc.wait()
            reader.join(timeout=5)
        wall = time.monotonic() - t0
        err.seek(0)
        stderr = err.read().decode("utf-8", "replace")
    text = b"".join(chunks).decode("utf-8", "replace")
    if killed is not None:
        row = killed
    else:
        try:
            row = json.loads(text)
        except ValueError:
            row = _died(proc.returncode, stderr, peak, limits)
    row["wall"] = round(wall, 6)
    row["peak_memory"] = max(int(row.get("peak_memory") or 0), peak)
    row["limits"] = limits.as_dict()
    return row


def _drain(fd: int, chunks: list[bytes]) -> None:
    with os.fdopen(fd, "rb") as f:
        while True:
            b = f.read(65536)
            if not b:
                return
            chunks.append(b)


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


_OUT_OF_MEMORY = re.compile(r"MemoryError|cannot (re)?allocate memory|unable to allocate|out of memory|"
                            r"bad_alloc", re.IGNORECASE)


def _died(code: int | None, stderr: str, peak: int, limits: Limits) -> dict[str, Any]:
    """The error row of a child that ended without writing its row."""
    if code is not None and code < 0:
        try:
            how = f"signal {signal.Signals(-code).name}"
        except ValueError:
            how = f"signal {-code}"
    else:
        how = f"exit status {code}"
    lines = [ln.strip() for ln in stderr.strip().splitlines() if ln.strip()]
    last = lines[-1:] or [""]
    said = next((ln for ln in reversed(lines[-5:]) if _OUT_OF_MEMORY.search(ln)), None)
    if said:  # a C library (GMP, flint, numpy) that could not allocate under RLIMIT_AS aborts
        last = [said]
    near = peak > 0.9 * limits.memory or said is not None
    kind = "memory" if near else "died"
    tail = f"; last words: {last[0][:300]}" if last[0] else ""
    cap = f" at {format_size(peak)}, out of memory under its cap of {format_size(limits.memory)}" if near else ""
    return _error(kind, f"the row's process died ({how}){cap}{tail}")


def run_local(jobs: Iterable[tuple[Any, Mapping[str, Any], Limits]], workers: int,
              on_done: Callable[[Any, dict[str, Any]], None]) -> None:
    """Run every ``(key, job, limits)`` in capped processes, at most ``workers`` at a time, and call
    ``on_done(key, row)`` in this thread as each row finishes (so nothing finished is lost if a
    later row, or the caller, stops)."""
    jobs = list(jobs)
    stop = threading.Event()
    with cf.ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = {pool.submit(run_capped, job, limits, stop): key for key, job, limits in jobs}
        try:
            for fut in cf.as_completed(futures):
                on_done(futures[fut], fut.result())
        except BaseException:  # interrupted: no new row starts, the running ones are killed
            stop.set()
            for fut in futures:
                fut.cancel()
            raise


if __name__ == "__main__":
    sys.exit(_child_main())
