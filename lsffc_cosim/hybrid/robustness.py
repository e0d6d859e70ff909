"""Robustness trials: the same hybrid run on perturbed plants (benchmark sigmas), seeded, in parallel.

Trial i draws its plant from ``numpy.random.default_rng([seed, i])`` (every perturbed parameter once, normal with the
benchmark's sigma, `rig.perturbation`) and its sensor noise from seed ``seed * 100003 + i + 1``, so a trial's result
does not depend on how many trials run or in which order they finish. Trials run in local processes by default
(``workers`` = CPU count) or on a Dask cluster (``scheduler`` = its address); results are handed to ``on_result``
as they arrive and aggregated (stable fraction, J statistics over the stable trials).
"""
from __future__ import annotations

import os
from dataclasses import replace
from typing import Callable

import numpy as np

from ..errors import InputError, RunError
from .rig import perturbation


def trial_setups(setup, trials: int, seed: int) -> list:
    if trials < 0:
        raise InputError(f"trials must be >= 0, got {trials}")
    out = []
    for i in range(trials):
        p = perturbation(np.random.default_rng([int(seed), i]))
        out.append((i, replace(setup, perturbation=p, seed=int(seed) * 100003 + i + 1)))
    return out


def run_trial(index: int, setup) -> dict:
    """One trial (importable top-level function, so process pools and Dask workers can run it)."""
    from .scenario import simulate

    try:
        run = simulate(setup)
    except RunError as exc:   # a component failure counts as an unstable trial, with the reason kept
        return {"index": index, "perturbation": setup.perturbation, "seed": setup.seed, "stable": False,
                "J": None, "message": str(exc)}
    return {"index": index, "perturbation": setup.perturbation, "seed": setup.seed, "stable": run.stable,
            "J": run.J, "J_actuator": run.J_actuator, "message": run.message, "wall_s": round(run.wall_s, 3)}


def aggregate(results: list[dict]) -> dict:
    """Stable fraction and per-criterion mean/std/min/max over the stable trials."""
    n = len(results)
    stable = [r for r in results if r["stable"] and r.get("J")]
    stats = {}
    if stable:
        for key in stable[0]["J"]:
            vals = np.array([r["J"][key] for r in stable], dtype=float)
            stats[key] = {"mean": float(vals.mean()), "std": float(vals.std()), "min": float(vals.min()),
                          "max": float(vals.max())}
    return {"n_trials": n, "n_stable": len(stable), "stable_fraction": (len(stable) / n) if n else None,
            "J_stats": stats}


def run_trials(setup, trials: int, seed: int = 0, scheduler: str | None = None, workers: int | None = None,
               on_result: Callable[[dict], None] | None = None, connect_timeout: str = "15s") -> list[dict]:
    """Run ``trials`` perturbed trials; returns their records sorted by index."""
    jobs = trial_setups(setup, trials, seed)
    if not jobs:
        return []
    results = []

    def take(r):
        results.append(r)
        if on_result is not None:
            on_result(r)

    if scheduler:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise InputError("--scheduler needs dask[distributed] installed (pip install 'lsffc-cosim[dask]')") \
                from None
        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot connect to the Dask scheduler {scheduler!r}: {exc}") from None
        if isinstance(setup.feedforward, (str, os.PathLike)):
            # workers need not share this machine's files: ship the fitted model itself (FMUs build there)
            from .feedforward import load_feedforward
            model = load_feedforward(setup.feedforward)
            jobs = [(i, replace(s, feedforward=model)) for i, s in jobs]
        futures = []
        try:
            futures = [client.submit(run_trial, i, s, pure=False) for i, s in jobs]
            for fut in as_completed(futures):
                take(fut.result())
        except BaseException:
            # Ctrl-C, SIGTERM or a failure here: the cluster must not go on computing trials nobody collects
            try:
                client.cancel(futures, force=True)
            except Exception:  # noqa: BLE001 - the scheduler may be gone already
                pass
            raise
        finally:
            client.close()
    else:
        n = workers if workers is not None else (os.cpu_count() or 1)
        if n <= 1 or len(jobs) == 1:
            for i, s in jobs:
                take(run_trial(i, s))
        else:
            import concurrent.futures as cf

            from ..workers import spawn_pool, stop_pool

            pool = spawn_pool(min(n, len(jobs)), initializer=_worker_signals)
            try:
                futs = [pool.submit(run_trial, i, s) for i, s in jobs]
                for f in cf.as_completed(futs):
                    take(f.result())
            except BaseException:
                stop_pool(pool)
                raise
            pool.shutdown()
    return sorted(results, key=lambda r: r["index"])


def _worker_signals() -> None:
    """Workers leave Ctrl-C (sent to the whole terminal group) to the parent, which stops them; SIGTERM kills
    them at once (the parent's handler is not inherited by spawned processes)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


__all__ = ["trial_setups", "run_trial", "run_trials", "aggregate"]
