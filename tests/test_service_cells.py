"""The service's cell registry (hrc_core.service.cells) on its own: what the HTTP and OPC UA faces share.

Most of the registry is tested through its faces (test_service_http.py, test_service_opcua.py); here is
what neither face shows directly: a change made by another process is noticed by one poll."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core.service.cells import CellRegistry
from hrc_core.store import RunStore

DISK_CSV = (DATA / "hard_disk_drive.csv").read_text()


@pytest.fixture
def two_registries(tmp_path):
    """Two registries on one store, as two processes would be (the service and the Live cell page)."""
    url = f"sqlite:///{tmp_path / 'runs.sqlite'}"
    a, b = RunStore(url), RunStore(url)
    yield CellRegistry(a), CellRegistry(b)
    a.close()
    b.close()


def test_one_poll_brings_a_cell_changed_elsewhere_up_to_date_and_tells_its_listeners(two_registries):
    here, elsewhere = two_registries
    new = elsewhere.create(product_csv=DISK_CSV, method="copilot")
    assert here.state(new.cell_id)["version"] == 1            # loaded here
    heard = []
    here.listen(lambda cell_id, state: heard.append((cell_id, state["version"])))
    assert here.poll() == []                                 # nothing changed yet
    task = new.state["assignments"]["human"]
    elsewhere.event(new.cell_id, event_id="e1", operator="human", type="done", task=task, time=2.0, version=1)
    assert here.poll() == [new.cell_id]
    assert heard == [(new.cell_id, 2)]
    assert here.poll() == []                                 # told once
    elsewhere.hold(new.cell_id, True)                         # holding changes the version and the flag
    assert here.poll() == [new.cell_id] and heard[-1] == (new.cell_id, 3)
