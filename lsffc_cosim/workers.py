"""Worker processes for independent units of work (a study's fits and runs, hybrid trials): spawned, never
forked (no inherited FMU instances or BLAS threads), and stopped at once when an error or a signal is on its way
up, so no worker and no resource tracker outlives the run."""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor


def spawn_pool(workers: int, initializer=None) -> ProcessPoolExecutor:
    """A process pool of ``workers`` spawned processes."""
    import multiprocessing

    return ProcessPoolExecutor(max_workers=int(workers), mp_context=multiprocessing.get_context("spawn"),
                               initializer=initializer)


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop ``pool`` now: queued units cancelled, the running ones' workers terminated (``shutdown`` alone would
    wait for every running unit), killed where SIGTERM does not end them."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.join(2.0)
        if proc.is_alive():   # a master run in the worker turns SIGTERM into that unit's exception
            proc.kill()
            proc.join(2.0)
    if manager is not None:
        # the executor's thread reaps the same workers (a broken pool): where it won the race our join saw
        # "no such child" and the worker still looks alive until that thread has set its exit code
        manager.join(5.0)
