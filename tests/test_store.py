"""The run history (SQLAlchemy 2 over SQLite): store, list, reopen, delete, survive a killed process."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import DATA
from hrc_core.cell import Cell
from hrc_core.dashboard.jobs import TrainingJob
from hrc_core.plan import Plan, validate_plan
from hrc_core.product import load_product
from hrc_core.settings import CellSettings
from hrc_core.store import DEFAULT_URL, ENV_VAR, RunStore, database_url, open_store
from hrc_core.training import TrainedAgents, TrainingSettings

ROOT = Path(__file__).resolve().parent.parent


def _add(store: RunStore, name="p", kpis=None, agents=b"agents") -> int:
    plan = {"product": {"components": 3}}
    return store.add_run(product_name=name, product_csv=b"id\n1\n", cell_settings={"weights": {"economic": 50},
                         "skill": "high"}, training_settings={"episodes": 7}, plan_json=json.dumps(plan),
                         kpis=kpis or {"makespan": 3.0}, agents=agents, comparisons={"copilot": {"makespan": 4}})


def test_database_url_comes_from_the_environment(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert database_url() == DEFAULT_URL == "sqlite:///runs.sqlite"
    monkeypatch.setenv(ENV_VAR, "sqlite:///elsewhere.sqlite")
    assert database_url() == "sqlite:///elsewhere.sqlite"


def test_add_list_get_delete(tmp_path):
    store = RunStore(f"sqlite:///{tmp_path / 'h.sqlite'}")
    a = _add(store, "first", {"makespan": 5.0, "episode_reward": 1.5})
    b = _add(store, "second")
    runs = store.list_runs()
    assert [r.id for r in runs] == [b, a]                      # newest first
    assert runs[1].product_name == "first" and runs[1].kpis["episode_reward"] == 1.5
    assert runs[1].skill == "high" and runs[1].episodes == 7 and runs[1].components == 3
    assert not hasattr(runs[0], "agents")                       # the list carries no blobs
    rec = store.get_run(a)
    assert rec.product_csv == b"id\n1\n" and rec.agents == b"agents"
    assert rec.comparisons == {"copilot": {"makespan": 4}} and rec.created_at.tzinfo is not None
    assert store.delete_run(a) is True
    assert store.get_run(a) is None and store.delete_run(a) is False
    assert [r.id for r in store.list_runs()] == [b] and store.count() == 1


def test_a_new_store_on_the_same_file_sees_every_run(tmp_path):
    url = f"sqlite:///{tmp_path / 'h.sqlite'}"
    first = RunStore(url)
    rid = _add(first)
    second = RunStore(url)                                      # nothing closed, nothing flushed by hand
    assert second.get_run(rid) is not None
    first.close()
    second.close()


def test_open_store_shares_one_store_per_url(tmp_path):
    url = f"sqlite:///{tmp_path / 'h.sqlite'}"
    assert open_store(url) is open_store(url)
    assert open_store(url) is not open_store(f"sqlite:///{tmp_path / 'other.sqlite'}")


def test_a_killed_process_loses_no_finished_run(tmp_path):
    """A process stores a run, then is killed (SIGKILL) mid-way through its next one."""
    db = tmp_path / "h.sqlite"
    script = textwrap.dedent(f"""
        import json, sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from hrc_core.store import RunStore
        s = RunStore({f"sqlite:///{db}"!r})
        rid = s.add_run(product_name="kept", product_csv=b"x", cell_settings={{}}, training_settings={{}},
                        plan_json=json.dumps({{"product": {{"components": 1}}}}), kpis={{"makespan": 1}})
        print(rid, flush=True)
        time.sleep(60)   # "training" the next run when the server is killed
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        rid = int(proc.stdout.readline())
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    rec = RunStore(f"sqlite:///{db}").get_run(rid)
    assert rec is not None and rec.product_name == "kept"


@pytest.mark.slow
def test_a_finished_job_is_stored_with_agents_that_load(tmp_path):
    url = f"sqlite:///{tmp_path / 'h.sqlite'}"
    product = load_product(DATA / "electric_meter.csv")
    data = (DATA / "electric_meter.csv").read_bytes()
    job = TrainingJob(product, data, CellSettings(skill="high"), TrainingSettings(episodes=5),
                      store=RunStore(url), exact_seconds=0).start()
    assert job.join(60)
    assert job.error is None and job.result.run_id is not None
    rec = RunStore(url).get_run(job.result.run_id)                # a fresh store, as after a restart
    assert rec.product_csv == data and rec.product_name == "electric_meter"
    plan = Plan.from_json(rec.plan_json)
    assert validate_plan(plan, product) == []
    assert rec.kpis == plan.kpis and rec.cell_settings["skill"] == "high"
    assert rec.training_settings["episodes"] == 5
    agents = TrainedAgents.load(rec.agents, product)
    assert isinstance(agents.cell, Cell)
    assert rec.comparisons["copilot"]["makespan"] > 0 and rec.comparisons["exact"]["status"] == "skipped"


def test_two_threads_store_at_once(tmp_path):
    import threading
    store = RunStore(f"sqlite:///{tmp_path / 'h.sqlite'}")
    ids = []
    threads = [threading.Thread(target=lambda: ids.extend(_add(store) for _ in range(10))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(ids)) == 20 and store.count() == 20


def test_sqlite_runs_in_wal_mode_and_readers_do_not_wait_for_a_writer(tmp_path):
    import sqlite3
    import threading
    url = f"sqlite:///{tmp_path / 'w.sqlite'}"
    store = RunStore(url)
    _add(store, "first")
    raw = sqlite3.connect(tmp_path / "w.sqlite", timeout=1)
    assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    raw.execute("BEGIN EXCLUSIVE")                       # a writer in the middle of a long transaction
    raw.execute("INSERT INTO runs (created_at, product_name, product_sha256, components, product_csv, "
                "cell_settings, training_settings, plan_json, kpis, comparisons, stopped, wall_seconds) "
                "VALUES ('2026-01-01', 'uncommitted', '', 1, x'00', '{}', '{}', '{}', '{}', '{}', 0, 0)")
    seen = []
    reader = threading.Thread(target=lambda: seen.append([r.product_name for r in RunStore(url).list_runs()]),
                              daemon=True)
    reader.start()
    reader.join(5)                                       # in rollback-journal mode it waits 30 s, then fails
    raw.rollback()
    raw.close()
    assert seen == [["first"]]


WRITER = """
import hashlib, json, sys
sys.path.insert(0, {root!r})
from hrc_core.store import RunStore
s = RunStore({url!r})
k = 0
while True:
    k += 1
    blob = hashlib.sha256(str(k).encode()).digest() * 40_000          # 1.3 MB, so a write takes a while
    rid = s.add_run(product_name=f"run {{k}}", product_csv=blob, cell_settings={{}}, training_settings={{}},
                    plan_json=json.dumps({{"product": {{"components": 1}}}}), kpis={{"k": k}}, agents=blob)
    print(rid, k, flush=True)
"""


def test_kill_9_mid_write_leaves_the_database_intact(tmp_path):
    import hashlib
    import sqlite3
    db = tmp_path / "k.sqlite"
    url = f"sqlite:///{db}"
    proc = subprocess.Popen([sys.executable, "-c", WRITER.format(root=str(ROOT), url=url)],
                            stdout=subprocess.PIPE, text=True)
    committed = []
    try:
        for _ in range(6):                               # let it commit some runs, then kill it mid-way
            committed.append(tuple(int(x) for x in proc.stdout.readline().split()))
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    raw = sqlite3.connect(db)
    assert raw.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
    raw.close()
    store = RunStore(url)
    for rid, k in committed:                             # every committed run is there, byte for byte
        rec = store.get_run(rid)
        blob = hashlib.sha256(str(k).encode()).digest() * 40_000
        assert rec.product_name == f"run {k}" and rec.product_csv == blob and rec.agents == blob
        assert rec.product_sha256 == hashlib.sha256(blob).hexdigest()
    assert store.count() >= len(committed)
    _add(store, "after")                                 # and it takes new runs
    assert store.list_runs()[0].product_name == "after"


def test_a_deleted_runs_id_is_never_given_again(tmp_path):
    store = RunStore(f"sqlite:///{tmp_path / 'runs.sqlite'}")
    a, b = _add(store), _add(store)
    assert store.delete_run(b)
    c = _add(store)
    assert c > b > a
    store.close()
    again = RunStore(f"sqlite:///{tmp_path / 'runs.sqlite'}")      # after a restart too
    assert again.delete_run(c) and _add(again) > c


def test_the_list_of_live_sessions_names_each_dispatcher(tmp_path):
    store = RunStore(f"sqlite:///{tmp_path / 'runs.db'}")
    common = dict(product_csv=b"id\n1\n", clock_start=0.0, components=1)
    keys = {"copilot alone": store.add_live(product_name="a", dispatch={"events": []}, **common),
            "repair": store.add_live(product_name="b", dispatch={"mode": "repair", "events": []}, **common),
            "rolling re-optimisation": store.add_live(product_name="c", dispatch={"mode": "rolling", "events": []},
                                                      **common),
            "run #4": store.add_live(product_name="d", dispatch={"events": []}, run_id=4, agents=b"x", **common),
            "saved agents": store.add_live(product_name="e", dispatch={"events": []}, agents=b"x", **common)}
    labels = {s.id: s.label() for s in store.list_live()}
    for who, key in keys.items():
        assert f"({who})" in labels[key]
