"""Running a study's rows on Ray: the only module that imports Ray (SPEC §8).

:class:`RayExecutor` starts a local Ray on this machine's cores (``workers``
CPUs, all of them by default), or joins an existing cluster by its address
(``ray start --head`` on one machine, ``ray start --address HEAD:6379`` on the
others; docs/studies.md). Each row is one Ray task of one CPU that calls
:func:`hrc_core.study.run_row`; the package travels with the job
(``runtime_env.py_modules``), so a worker needs only the requirements
installed, not this checkout. At most ``2 × workers`` rows are in flight, and
rows are yielded as they finish, whatever their order.
"""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Iterable, Iterator

from .study import RowResult, RowSpec, run_row

PACKAGE_DIR = Path(__file__).resolve().parent


def _run_remote(spec: RowSpec) -> RowResult:
    from .agents import configure_torch_threads
    configure_torch_threads(1)
    return run_row(spec)


class RayExecutor:
    """Rows as Ray tasks; ``address`` None starts a local Ray, else joins that cluster."""

    def __init__(self, address: str | None = None, workers: int | None = None):
        import ray
        self.ray = ray
        t0 = time.perf_counter()
        env = {"py_modules": [str(PACKAGE_DIR)],
               "env_vars": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}}
        kwargs = dict(runtime_env=env, log_to_driver=False, include_dashboard=False)
        if address:
            kwargs.pop("include_dashboard")
            ray.init(address=address, **kwargs)
        else:
            # "local": a new Ray of its own, even when this machine runs a cluster (ray start)
            ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, **kwargs)
        self.startup_seconds = time.perf_counter() - t0
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = max(1, min(workers or cpus, cpus))
        # a local Ray has exactly ``workers`` CPUs; on a cluster, ``--workers`` caps the rows in flight
        self.limit = self.workers if (address and workers) else 2 * self.workers
        self._task = ray.remote(num_cpus=1, max_retries=2)(_run_remote)

    def run(self, specs: Iterable[RowSpec]) -> Iterator[RowResult]:
        ray = self.ray
        pending = iter(specs)
        in_flight: list = []
        limit = self.limit

        def fill():
            while len(in_flight) < limit:
                spec = next(pending, None)
                if spec is None:
                    return
                in_flight.append(self._task.remote(spec))

        fill()
        try:
            while in_flight:
                # a timeout, so that an interrupt (Ctrl-C, the page's Stop) is handled within a second
                ready, _ = ray.wait(in_flight, num_returns=1, timeout=1.0)
                for ref in ready:
                    in_flight.remove(ref)
                    yield ray.get(ref)
                fill()
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        self.ray.shutdown()
