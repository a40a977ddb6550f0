"""Sweeps: many problems x algorithms x seeds from one spec file, on this machine or on a
Dask cluster, resumable; the same job list and output folder as ``lqc sweep``.

    import lqc
    lqc.sweep("examples/sweeps/fig2_seeds.toml", "results/fig2-seeds")      # this machine
    from dask.distributed import Client
    client = Client("tcp://scheduler:8786")        # or LocalCluster(), dask-jobqueue, ...
    lqc.sweep("examples/sweeps/fig2_seeds.toml", "results/fig2-seeds", client=client)

With a client every job is one Dask task (the Rust core releases the GIL while it runs);
the run files come back to this process, which writes ``output/runs/<id>.json`` as each
finishes and the tables (``jobs.csv``, ``iterations.csv``, ``plots/``) at the end. Job
seeds derive from the spec only, so the tables equal the local command's (apart from the
``seconds`` columns). Problem files named by the spec must be readable by the workers at
the same path (a shared file system).
"""
import os
from typing import Optional

from . import _lqc  # type: ignore[attr-defined]  # the compiled core: private, no stub
from ._errors import InvalidInputError
from ._results import SweepReport

__all__ = ["sweep"]


def _run_job(job, threads=1):
    """One Dask task: the job's run file as JSON text (None if it was interrupted)."""
    return _lqc.sweep_job(job, threads)


def _report(d, **changes) -> SweepReport:
    fields = dict(d, **changes)
    return SweepReport(output=fields["output"], total=int(fields["total"]), before=int(fields["before"]),
                       done=int(fields["done"]), failed=int(fields["failed"]), plots=list(fields["plots"]),
                       interrupted=bool(fields["interrupted"]), lost=list(fields.get("lost", [])))


#: What a Dask future raises when its worker died or its task was cancelled: the job did
#: not run (it runs on resume). Any other exception is the task's own, and is raised.
_LOST = {"KilledWorker", "CancelledError", "FutureCancelledError", "CommClosedError", "StreamClosedError"}


def _client(client):
    """A dask.distributed.Client: the one given, or one connected to a scheduler address."""
    if isinstance(client, str):
        from dask.distributed import Client
        try:
            return Client(client, timeout=10)
        except Exception as e:
            raise InvalidInputError(f"client={client!r}: no Dask scheduler answered there ({type(e).__name__}: "
                                    f"{e})") from e
    if not (callable(getattr(client, "map", None)) and callable(getattr(client, "cancel", None))):
        raise InvalidInputError(f"client must be a dask.distributed.Client or a scheduler address such as "
                                f"'tcp://host:8786', got {type(client).__name__}")
    return client


def _own_learners(spec, output, learners, threads, lock):
    """Run the pending jobs of a user's learner (``algorithm = "python:NAME"``) here, each
    with the learner ``learners[NAME](problem, **settings)`` makes; returns how many ran.
    A name the spec uses but ``learners`` lacks is refused before any job runs."""
    import json
    pending = [(i, j, json.loads(j)["run"]["algorithm"]) for i, j in _lqc.sweep_plan(spec, output, lock)]
    own = [(i, j, a[len("python:"):]) for i, j, a in pending if a.startswith("python:")]
    missing = sorted({name for _, _, name in own if name not in (learners or {})})
    if missing:
        raise InvalidInputError(f"{spec}: the spec runs the Python learner(s) {', '.join(missing)}: give "
                                f"lqc.sweep(..., learners={{{missing[0]!r}: factory}}) with factory(problem, "
                                f"**settings) -> an object with update(policy, sample)")
    for name, factory in (learners or {}).items():
        if not callable(factory):
            raise InvalidInputError(f"learners[{name!r}] must be a callable factory(problem, **settings), "
                                    f"got {type(factory).__name__}")
    for job_id, job, name in own:
        run = _lqc.sweep_job_with(job, learners[name], threads or 1)
        if run is not None:
            _lqc.sweep_store(output, job_id, run)
    return len(own)


def sweep(spec, output, client=None, *, jobs: Optional[int] = None, threads: Optional[int] = None,
          quiet: bool = True, learners: Optional[dict] = None, cancel=None) -> SweepReport:
    """Run the sweep ``spec`` into the folder ``output``, here or on a Dask cluster.

    Parameters
    ----------
    spec : str or os.PathLike
        The sweep spec (``.toml`` or ``.json``; see the README's "Sweeps").
    output : str or os.PathLike
        The folder (created if needed; a sweep already there is resumed).
    client : dask.distributed.Client or str, optional
        None runs the jobs here, as ``lqc sweep``; a client (or a scheduler's address,
        ``"tcp://host:8786"``, connected to here) runs each job as a task. A task that
        raises stops the sweep with its exception (naming the job; what is done is kept);
        a task lost with its worker is listed in ``lost`` and runs on resume.
    jobs : int, optional
        Local sweeps: small jobs side by side (default one per thread).
    threads : int, optional
        Local: threads in all (default every core); Dask: threads of each task (default 1).
    quiet : bool
        Local sweeps: no plan line on stderr.
    cancel : lqc.Cancel, optional
        Local sweeps: a token whose ``cancel()``, from any thread, stops the sweep as
        Ctrl-C does (the tables of the jobs done are written).
    learners : dict, optional
        Your own learners by name: a ``[[run]]`` with ``algorithm = "python:NAME"`` runs
        ``learners[NAME](problem, **settings)`` (the job's :class:`lqc.Problem` and the
        run's other keys; driver keys such as ``iterations`` and ``seed`` go to the driver)
        on the library's driver (see :func:`lqc.model_free`), here, before the other jobs;
        its rows join the same tables.

    Returns
    -------
    SweepReport
        Jobs in the spec, done before, done now, failed, the figures, whether it was
        interrupted and (Dask) the tasks lost with a worker.

    Raises
    ------
    InvalidInputError
        A bad spec (one line naming the spec, the ``[[run]]`` and the key), ``jobs`` with
        a client, a ``client`` that is neither a Client nor an address that answers, or a
        folder another sweep is writing (another process's, or another thread's call: the
        folder's lock is held for the whole call, local or on Dask).
    KeyboardInterrupt
        Ctrl-C: the tables of the jobs done are written; ``.partial`` is the report.

    Examples
    --------
    >>> import lqc, pathlib, tempfile
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "spec.toml").write_text('[problem]\\nn = 4\\nk = 2\\nseed = [1, 2]\\n[[run]]\\nalgorithm = "ipo"\\niterations = 5\\n')
    >>> r = lqc.sweep(d / "spec.toml", d / "out")
    >>> r.total, r.done, r.failed
    (2, 2, 0)
    """
    spec, output = os.fspath(spec), os.fspath(output)
    if client is not None and jobs is not None:
        raise InvalidInputError("jobs= applies to a local sweep; a Dask sweep runs one task per job")
    # The folder's lock, held for the whole call: no other sweep (another process, or
    # another thread's call) writes there meanwhile; the kernel releases it if we die.
    from . import _cancellable  # type: ignore[attr-defined]  # a private helper of the package, no stub
    lock = _lqc.sweep_lock(output)
    try:
        return _cancellable(cancel, lambda: _sweep_locked(spec, output, client, jobs, threads, quiet, learners, lock))
    finally:
        lock.release()


def _sweep_locked(spec, output, client, jobs, threads, quiet, learners, lock):
    own = _own_learners(spec, output, learners, threads, lock)
    if client is None:
        try:
            r = _lqc.sweep_local(spec, output, jobs, threads, quiet, lock)
            return _report(r, before=int(r["before"]) - own)
        except KeyboardInterrupt as e:
            if isinstance(getattr(e, "partial", None), dict):
                setattr(e, "partial", _report(getattr(e, "partial")))
            raise
    client = _client(client)
    from dask.distributed import as_completed

    pending = _lqc.sweep_plan(spec, output, lock)
    lost = []
    if pending:
        ids = [i for i, _ in pending]
        keys = [f"lqc-sweep-{i}" for i in ids]
        futures = client.map(_run_job, [j for _, j in pending], [threads or 1] * len(pending), key=keys)
        by_key = dict(zip(keys, ids))
        try:
            for future in as_completed(futures):
                try:
                    run = future.result()
                except Exception as e:
                    if type(e).__name__ in _LOST:  # a worker died: not done, runs on resume
                        lost.append((by_key[future.key], repr(e)))
                        continue
                    # The task's own error: stop, keep what is done, and say which job.
                    client.cancel(futures)
                    _lqc.sweep_tables(spec, output, lock)
                    raise type(e)(f"job {by_key[future.key]}: {e}") from e
                if run is not None:
                    _lqc.sweep_store(output, by_key[future.key], run)
        except KeyboardInterrupt as e:
            client.cancel(futures)
            setattr(e, "partial", _report(_lqc.sweep_tables(spec, output, lock)))
            raise
    report = _lqc.sweep_tables(spec, output, lock)
    return _report(report, before=report["total"] - len(pending) - own, lost=lost)
