"""Chunked, resumable batch jobs, here or on a Ray cluster (optional: ``pip install ".[ray]"``).

``armada generate-tasks``, ``armada plan-experts`` and ``armada evaluate`` split their work into
resumable chunks whose results depend only on the job's parameters and the chunk's range
(:func:`run_resumable`: the job's parameters in ``manifest.json`` (:func:`claim`), chunk k in
``chunk_{k:06d}`` files written atomically, a rerun keeping the chunks already written). With
``--ray [ADDRESS]`` (Python: ``ray_address``) each chunk runs as a Ray task (the C++ code inside
it releases the GIL and uses the chunk's threads), and the driver writes each result as it
arrives, exactly as the local loop writes it: the output is bit-identical to a single-machine
run of the same seed and chunking. A task whose worker dies (a killed process, a lost node) is
retried by Ray, so no chunk is lost.

``ADDRESS`` is a running cluster's address ("auto", "HOST:6379", "ray://HOST:10001"); without
it, Ray connects to a cluster started on this machine by ``ray start`` or starts a local one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

LOCAL = None
"""``ray_address`` value for the single-machine path (no Ray)."""

#: Times Ray reruns a chunk whose worker died before giving up.
MAX_RETRIES = 3


def _ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("running on a cluster needs Ray: pip install \"armada[ray]\" (or pip install ray)") from e
    return ray


def init(address: str | None = "") -> Any:
    """Connects to (or starts) Ray once per process and returns the ``ray`` module. ``address``:
    "" for Ray's default (a cluster started on this machine by ``ray start``, else a new local
    one), or a cluster address."""
    ray = _ray()
    if not ray.is_initialized():
        ray.init(address=address or None, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    return ray


def run_chunks(fn: Callable, jobs: Sequence[tuple], on_result: Callable[[int, Any], None],
               ray_address: str | None = LOCAL, num_cpus: float = 1, shared: Iterable[tuple[int, Any]] = ()) -> None:
    """Runs ``fn(*jobs[i])`` for every i and calls ``on_result(i, result)`` for each: locally in
    order, or (``ray_address`` not None) as Ray tasks of ``num_cpus`` CPUs each, in the order they
    finish. ``shared`` lists (argument position, value) pairs common to every job, which Ray
    stores once (``ray.put``) instead of once per task; locally they are passed as they are.
    ``fn`` must be a module-level function (Ray imports it by name on the workers)."""
    shared = list(shared)
    if ray_address is LOCAL:
        for i, args in enumerate(jobs):
            args = list(args)
            for pos, value in shared:
                args.insert(pos, value)
            on_result(i, fn(*args))
        return
    if not jobs:
        return
    ray = init(ray_address)
    refs = [(pos, ray.put(value)) for pos, value in shared]
    remote = ray.remote(num_cpus=num_cpus, max_retries=MAX_RETRIES)(fn)
    index = {}
    for i, args in enumerate(jobs):
        args = list(args)
        for pos, ref in refs:
            args.insert(pos, ref)
        index[remote.remote(*args)] = i
    pending = list(index)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            on_result(index[ref], ray.get(ref))


def claim(out, params: dict, holds: str = "another job") -> None:
    """Records the parameters of a resumable job in ``out/manifest.json``, or checks them against
    the ones already there: ValueError ("OUT holds HOLDS {...}; choose another out") where they
    differ, so that a rerun never mixes the chunks of two jobs."""
    manifest = Path(out) / "manifest.json"
    if manifest.exists():
        old = json.loads(manifest.read_text())
        if old != params:
            raise ValueError(f"{out} holds {holds} {old}; choose another out")
    else:
        Path(out).mkdir(parents=True, exist_ok=True)
        manifest.write_text(json.dumps(params, indent=2))


def chunk_path(directory, k: int, suffix: str) -> Path:
    """The file of chunk ``k`` of a resumable job: ``directory/chunk_{k:06d}{suffix}``."""
    return Path(directory) / f"chunk_{k:06d}{suffix}"


def run_resumable(directory, suffix: str, sizes: Sequence[int], fn: Callable, jobs: Sequence[tuple],
                  load: Callable[[str], Any], save: Callable[[Any, str], None],
                  on_result: Callable[[int, Any, bool], None] | None = None, count: Callable[[Any], int] = len,
                  ray_address: str | None = LOCAL, num_cpus: float = 1, shared: Iterable[tuple[int, Any]] = ()) -> None:
    """Runs a resumable chunked job: chunk k (``sizes[k]`` items) is ``fn(*jobs[k])``, kept in
    :func:`chunk_path` ``(directory, k, suffix)``.

    A chunk whose file ``load(path)`` reads with ``count(result) == sizes[k]`` is kept (a damaged
    file, one that raises ValueError, or one of another size is run again); the others run
    through :func:`run_chunks` (here in order, or on Ray as they finish) and each is written with
    ``save(result, path)`` (atomically: the savers of the job's types write a temporary file and
    rename it) as it arrives. ``on_result(k, result, kept)`` sees every chunk, kept ones first.
    With ``directory`` None nothing is read or written: every chunk runs."""
    pending = []
    for k, size in enumerate(sizes):
        path = chunk_path(directory, k, suffix) if directory is not None else None
        if path is not None and path.exists():
            try:
                result = load(str(path))
            except ValueError:
                result = None  # damaged (an interrupted write of an older version): run it again
            if result is not None and count(result) == size:
                if on_result is not None:
                    on_result(k, result, True)
                continue
        pending.append(k)

    def write(i: int, result) -> None:
        k = pending[i]
        if directory is not None:
            save(result, str(chunk_path(directory, k, suffix)))
        if on_result is not None:
            on_result(k, result, False)

    run_chunks(fn, [jobs[k] for k in pending], write, ray_address=ray_address, num_cpus=num_cpus, shared=shared)
