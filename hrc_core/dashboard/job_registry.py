"""The server's heavy work: at most a few cores' worth at once, found again by their browser's key.

One :class:`JobRegistry` per server process (:func:`registry`). The Plan
page starts a :class:`hrc_core.dashboard.jobs.TrainingJob` through :meth:`JobRegistry.start`
under the browser's key (:mod:`hrc_core.dashboard.browser_session`), the Trade-offs page its study
(:class:`hrc_core.dashboard.study_job.StudyJob`, as many cores as its workers), and the Plan page's
"Plan with these agents" holds one core while it plans (:meth:`JobRegistry.hold`: an exact solve of up
to 120 s in the page's thread), so that

* no more than ``limit`` cores are busy with them at once (``HRC_MAX_TRAINING_JOBS``,
  default: the number of CPU cores; a training run is one, a study its workers); more is refused
  with a message (issue 26: studies and saved-agents plans were not counted);
* a reloaded page (same key) finds its job (:meth:`JobRegistry.find`) and
  shows its progress again, with its Stop button;
* a job whose browser sessions have all gone (tab closed, no reload) is
  cancelled once ``grace_seconds`` have passed without one (``HRC_JOB_GRACE_SECONDS``,
  default 120 s): it stops after the episode in hand, skips the exact
  optimum, and its plan is still built and kept in the history (marked
  stopped early), so nothing finished is lost.

Whether a session is alive is asked of a callable the page passes (Streamlit's
runtime knows); this module knows nothing of Streamlit.
"""
from __future__ import annotations

import os
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable

LIMIT_ENV = "HRC_MAX_TRAINING_JOBS"
GRACE_ENV = "HRC_JOB_GRACE_SECONDS"
DEFAULT_GRACE_SECONDS = 120.0
REAP_EVERY = 2.0
"""Seconds between two checks of the reaper thread."""


class JobLimitReached(RuntimeError):
    """The server already runs as much heavy work as it allows; nothing was started."""


def default_limit() -> int:
    """``$HRC_MAX_TRAINING_JOBS`` when set to a positive integer, else the CPU cores."""
    raw = os.environ.get(LIMIT_ENV, "").strip()
    if raw:
        try:
            n = int(raw)
        except ValueError:
            raise ValueError(f"{LIMIT_ENV} must be a whole number of jobs, not {raw!r}") from None
        if n < 1:
            raise ValueError(f"{LIMIT_ENV} must be at least 1, not {n}")
        return n
    return os.cpu_count() or 1


def default_grace() -> float:
    raw = os.environ.get(GRACE_ENV, "").strip()
    try:
        return max(0.0, float(raw)) if raw else DEFAULT_GRACE_SECONDS
    except ValueError:
        raise ValueError(f"{GRACE_ENV} must be a number of seconds, not {raw!r}") from None


@dataclass
class _Entry:
    job: object
    sessions: set = field(default_factory=set)
    alive: Callable[[str], bool] | None = None
    orphaned_since: float | None = None
    cancelled: bool = False
    finished_at: float | None = None
    cores: int = 1


class _Held:
    """Work done in the caller's thread while :meth:`JobRegistry.hold` counts it."""

    finished = False

    def start(self) -> None:
        pass

    def stop(self) -> None:
        pass


class JobRegistry:
    """Running training jobs by browser key (thread-safe)."""

    def __init__(self, limit: int | None = None, grace_seconds: float | None = None,
                 clock: Callable[[], float] = time.monotonic, reap_thread: bool = True):
        self.limit = default_limit() if limit is None else int(limit)
        self.grace_seconds = default_grace() if grace_seconds is None else float(grace_seconds)
        self._clock = clock
        self._lock = threading.Lock()
        self._jobs: dict[str, _Entry] = {}
        self._reaper: threading.Thread | None = None
        self._reap_thread = reap_thread

    # ------------------------------------------------------------ the page's side
    def running(self) -> int:
        """Jobs still training or building their plan."""
        with self._lock:
            self._forget_finished()
            return sum(not e.job.finished for e in self._jobs.values())

    def busy_cores(self) -> int:
        """Cores taken by the jobs still running."""
        with self._lock:
            self._forget_finished()
            return sum(e.cores for e in self._jobs.values() if not e.job.finished)

    def start(self, key: str, job, session_id: str | None = None,
              alive: Callable[[str], bool] | None = None, cores: int = 1):
        """Start ``job`` (not yet started) under ``key``, taking ``cores`` of the limit; raises
        :class:`JobLimitReached` when they are not free.

        ``session_id`` is the browser session that started it and ``alive``
        tells whether a session id is still connected.
        """
        cores = max(1, int(cores))
        with self._lock:
            self._forget_finished()
            old = self._jobs.get(key)
            if old is not None and not old.job.finished:
                raise JobLimitReached("this browser already has a run training; stop it or wait for it")
            if cores > self.limit:
                raise JobLimitReached(f"it would take {cores} cores and the server allows {self.limit} for training, "
                                      f"studies and plans at once ({LIMIT_ENV}); ask for fewer")
            busy = sum(e.cores for e in self._jobs.values() if not e.job.finished)
            if busy + cores > self.limit:
                raise JobLimitReached(f"the server is already busy with training, studies or plans on {busy} of "
                                      f"the {self.limit} cores its limit allows ({LIMIT_ENV}); try again when "
                                      "one has finished")
            entry = _Entry(job, {session_id} if session_id else set(), alive, cores=cores)
            self._jobs[key] = entry
        job.start()
        self._ensure_reaper()
        return job

    @contextmanager
    def hold(self, key: str, cores: int = 1):
        """Count work done in the caller's thread (``with registry().hold(key): ...``) against the limit;
        raises :class:`JobLimitReached` when it is full, as :meth:`start` does."""
        held = _Held()
        self.start(key, held, cores=cores)
        try:
            yield
        finally:
            held.finished = True
            self.release(key)

    def find(self, key: str, session_id: str | None = None):
        """The job of ``key`` (running or just finished), attaching ``session_id`` to it; or None."""
        with self._lock:
            entry = self._jobs.get(key)
            if entry is None:
                return None
            if session_id:
                entry.sessions.add(session_id)
            entry.orphaned_since = None
            return entry.job

    def release(self, key: str) -> None:
        """The session took the finished job's result: forget it."""
        with self._lock:
            entry = self._jobs.get(key)
            if entry is not None and entry.job.finished:
                del self._jobs[key]

    def was_cancelled(self, key: str) -> bool:
        with self._lock:
            entry = self._jobs.get(key)
            return bool(entry and entry.cancelled)

    # ------------------------------------------------------------ the reaper
    def reap(self) -> list[str]:
        """Cancel the jobs whose sessions have all been gone for the grace time; returns their keys."""
        now = self._clock()
        cancelled = []
        with self._lock:
            for key, entry in self._jobs.items():
                if entry.cancelled or entry.job.finished:
                    continue
                if entry.alive is None or not entry.sessions:
                    continue  # nobody can tell: never cancel blindly
                try:
                    gone = not any(entry.alive(s) for s in entry.sessions)
                except Exception:  # noqa: BLE001 - a failing check must not cancel anything
                    gone = False
                if not gone:
                    entry.orphaned_since = None
                    continue
                if entry.orphaned_since is None:
                    entry.orphaned_since = now
                if now - entry.orphaned_since >= self.grace_seconds:
                    entry.cancelled = True
                    cancel = getattr(entry.job, "cancel", None) or entry.job.stop
                    cancel()
                    cancelled.append(key)
        return cancelled

    def _forget_finished(self) -> None:
        # a finished job nobody took is kept two grace times (a late reload still finds its result;
        # the history has it in any case)
        now = self._clock()
        for key, e in list(self._jobs.items()):
            if not e.job.finished:
                continue
            if e.finished_at is None:
                e.finished_at = now
            elif now - e.finished_at >= 2 * max(self.grace_seconds, 1.0):
                del self._jobs[key]

    def _ensure_reaper(self) -> None:
        if not self._reap_thread:
            return
        with self._lock:
            if self._reaper is not None and self._reaper.is_alive():
                return
            self._reaper = threading.Thread(target=self._reap_loop, name="hrc-job-reaper", daemon=True)
            self._reaper.start()

    def _reap_loop(self) -> None:
        while True:
            time.sleep(REAP_EVERY)
            self.reap()
            with self._lock:
                if not any(not e.job.finished for e in self._jobs.values()):
                    self._reaper = None
                    return


_REGISTRY: JobRegistry | None = None
_REGISTRY_LOCK = threading.Lock()


def registry() -> JobRegistry:
    """The server's one registry (created on first use from the environment's settings)."""
    global _REGISTRY
    with _REGISTRY_LOCK:
        if _REGISTRY is None:
            _REGISTRY = JobRegistry()
        return _REGISTRY
