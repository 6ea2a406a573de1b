"""The server's training jobs: a cap, found again by key, cancelled when their sessions are gone."""
from __future__ import annotations

import threading
import time

import pytest

from hrc_core.dashboard.job_registry import JobLimitReached, JobRegistry, default_limit


class FakeJob:
    """A job that runs until told to stop (no training: the registry is what is tested)."""

    def __init__(self):
        self.started = self.stopped = self.cancelled = False
        self._done = threading.Event()

    def start(self):
        self.started = True
        return self

    def stop(self):
        self.stopped = True

    def cancel(self):
        self.cancelled = True

    def finish(self):
        self._done.set()

    @property
    def finished(self):
        return self._done.is_set()


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_the_cap_refuses_one_job_too_many_and_frees_a_place_when_one_ends():
    reg = JobRegistry(limit=2, grace_seconds=10, reap_thread=False)
    a, b, c = FakeJob(), FakeJob(), FakeJob()
    reg.start("ka", a)
    reg.start("kb", b)
    with pytest.raises(JobLimitReached, match="limit"):
        reg.start("kc", c)
    assert not c.started and reg.running() == 2
    a.finish()
    reg.start("kc", c)
    assert c.started and reg.running() == 2


def test_one_browser_cannot_start_a_second_job_while_its_first_runs():
    reg = JobRegistry(limit=4, reap_thread=False)
    reg.start("k", FakeJob())
    with pytest.raises(JobLimitReached, match="already has a run"):
        reg.start("k", FakeJob())


def test_a_reloaded_session_finds_its_job_and_a_released_one_is_gone():
    reg = JobRegistry(limit=2, reap_thread=False)
    job = reg.start("k", FakeJob(), "s1", lambda s: True)
    assert reg.find("k", "s2") is job and reg.find("other") is None
    reg.release("k")                       # still running: kept
    assert reg.find("k") is job
    job.finish()
    reg.release("k")
    assert reg.find("k") is None


def test_a_job_whose_sessions_are_gone_is_cancelled_after_the_grace_time_only():
    clock = Clock()
    alive = {"s1": True}
    reg = JobRegistry(limit=2, grace_seconds=30, clock=clock, reap_thread=False)
    job = reg.start("k", FakeJob(), "s1", lambda s: alive.get(s, False))
    assert reg.reap() == [] and not job.cancelled
    alive["s1"] = False                    # the tab was closed
    clock.t = 1
    assert reg.reap() == []
    clock.t = 20
    assert reg.reap() == [] and not job.cancelled
    clock.t = 31.5
    assert reg.reap() == ["k"] and job.cancelled and reg.was_cancelled("k")


def test_a_reload_within_the_grace_time_keeps_the_job():
    clock = Clock()
    alive = {"s1": False}
    reg = JobRegistry(limit=2, grace_seconds=30, clock=clock, reap_thread=False)
    job = reg.start("k", FakeJob(), "s1", lambda s: alive.get(s, False))
    reg.reap()
    clock.t = 25
    assert reg.find("k", "s2") is job      # the reloaded page attaches its new session
    alive["s2"] = True
    clock.t = 100
    assert reg.reap() == [] and not job.cancelled


def test_the_limit_setting_defaults_to_the_cores_and_refuses_nonsense(monkeypatch):
    import os
    monkeypatch.delenv("HRC_MAX_TRAINING_JOBS", raising=False)
    assert default_limit() == (os.cpu_count() or 1)
    monkeypatch.setenv("HRC_MAX_TRAINING_JOBS", "3")
    assert default_limit() == 3
    for bad in ("0", "many"):
        monkeypatch.setenv("HRC_MAX_TRAINING_JOBS", bad)
        with pytest.raises(ValueError, match="HRC_MAX_TRAINING_JOBS"):
            default_limit()


def test_a_real_cancelled_job_stops_early_and_is_still_kept(tmp_path):
    from hrc_core.dashboard.jobs import TrainingJob
    from hrc_core.product import load_product
    from hrc_core.settings import CellSettings
    from hrc_core.store import RunStore
    from hrc_core.training import TrainingSettings
    from conftest import DATA
    data = (DATA / "hard_disk_drive.csv").read_bytes()
    store = RunStore(f"sqlite:///{tmp_path / 'runs.sqlite'}")
    # no early stopping: on a slow machine it could end the run before the cancel below, and the run would
    # not be the cancel's to stop
    job = TrainingJob(load_product(data), data, CellSettings(), TrainingSettings(episodes=5000, early_stop=None),
                      store=store, exact_seconds=30)
    job.start()
    while job.snapshot(rewards=False).episode < 2:
        time.sleep(0.01)
    job.cancel()
    assert job.join(60)
    out = job.result
    # the exact plan came first (the planning path), so it is there; the training was cut short
    assert out.stopped and len(out.plan.training["episode_rewards"]) < 5000 and out.exact.plan is not None
    assert out.run_id is not None and store.count() == 1
