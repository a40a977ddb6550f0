"""Sweeps: many problems x algorithms x seeds from one spec file, on this machine or on a
Dask cluster, resumable; the same job list and output folder as ``lqc sweep``.

    >>> import lqc
    >>> lqc.sweep("examples/sweeps/fig2_seeds.toml", "results/fig2-seeds")      # this machine
    >>> from dask.distributed import Client
    >>> client = Client("tcp://scheduler:8786")        # or LocalCluster(), dask-jobqueue, ...
    >>> lqc.sweep("examples/sweeps/fig2_seeds.toml", "results/fig2-seeds", client=client)

With a client every job is one Dask task (the Rust core releases the GIL while it runs);
the run files come back to this process, which writes ``output/runs/<id>.json`` as each
finishes and the tables (``jobs.csv``, ``iterations.csv``, ``plots/``) at the end. Job
seeds derive from the spec only, so the tables equal the local command's (apart from the
``seconds`` columns). Problem files named by the spec must be readable by the workers at
the same path (a shared file system).
"""
import os

from . import _lqc
from ._errors import InvalidInputError

__all__ = ["sweep"]


def _run_job(job, threads=1):
    """One Dask task: the job's run file as JSON text (None if it was interrupted)."""
    return _lqc.sweep_job(job, threads)


def sweep(spec, output, client=None, *, jobs=None, threads=None, quiet=True):
    """Run the sweep ``spec`` (a .toml or .json file) into the folder ``output``.

    client: None runs the jobs here (as ``lqc sweep``: ``jobs`` small jobs side by side,
    ``threads`` threads in all); a ``dask.distributed.Client`` runs each job as a task with
    ``threads`` threads (default 1: one job per Dask worker thread).

    Jobs already done in ``output`` (their run file exists) are not run again; a job that
    fails is recorded with its error and the others go on. Ctrl-C stops the sweep, writes
    the tables of the jobs done and raises KeyboardInterrupt (``.partial`` is the report).

    Returns a dict: output, total, before (done before this call), done, failed, plots,
    interrupted.
    """
    spec, output = os.fspath(spec), os.fspath(output)
    if client is None:
        return _lqc.sweep_local(spec, output, jobs, threads, quiet)
    if jobs is not None:
        raise InvalidInputError("jobs= applies to a local sweep; a Dask sweep runs one task per job")
    from dask.distributed import as_completed

    pending = _lqc.sweep_plan(spec, output)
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
                except Exception as e:  # a worker died or the task was lost: not done, run on resume
                    lost.append((by_key[future.key], repr(e)))
                    continue
                if run is not None:
                    _lqc.sweep_store(output, by_key[future.key], run)
        except KeyboardInterrupt as e:
            client.cancel(futures)
            e.partial = _lqc.sweep_tables(spec, output)
            raise
    report = _lqc.sweep_tables(spec, output)
    report["before"] = report["total"] - len(pending)
    report["lost"] = lost
    return report
