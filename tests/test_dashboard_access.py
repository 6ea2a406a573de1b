"""The optional shared password (hrc_core.dashboard.access and hrc_gate.py on every page)."""
from __future__ import annotations

from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from hrc_core.dashboard.access import ENV_VAR, configured_password, password_matches

APP = str(Path(__file__).resolve().parent.parent / "app.py")
PAGES = ["pages/1_Product.py", "pages/2_Plan.py", "pages/3_History.py", "pages/4_Live_cell.py",
         "pages/5_Ergonomics.py"]


class NoSecretsFile(dict):
    def get(self, *args):
        raise FileNotFoundError("no secrets.toml")


def test_where_the_password_comes_from():
    assert configured_password({}, {}) is None
    assert configured_password(NoSecretsFile(), {}) is None
    assert configured_password({"app_password": ""}, {ENV_VAR: ""}) is None
    assert configured_password({"app_password": "from-secrets"}, {}) == "from-secrets"
    assert configured_password({"app_password": "from-secrets"}, {ENV_VAR: "from-env"}) == "from-env"


def test_password_matches():
    assert password_matches("s3cret", "s3cret") and not password_matches("s3cre", "s3cret")
    assert password_matches("pässwort", "pässwort") and not password_matches("", "x")


@pytest.fixture(autouse=True)
def database(tmp_path, monkeypatch):
    monkeypatch.setenv("HRC_DATABASE_URL", f"sqlite:///{tmp_path / 'runs.sqlite'}")
    monkeypatch.delenv(ENV_VAR, raising=False)
    monkeypatch.setattr("hrc_gate.WRONG_GUESS_SECONDS", 0.0)


def _locked(at) -> bool:
    return [t.label for t in at.text_input] == ["Password"] and not at.dataframe and not at.button


def test_without_a_password_every_page_opens():
    at = AppTest.from_file(APP, default_timeout=30).run()
    assert not at.text_input and not at.exception
    for page in PAGES:
        at.switch_page(page).run()
        assert not at.exception and not [t for t in at.text_input if t.label == "Password"], page


def test_with_a_password_every_page_asks_for_it_first(monkeypatch):
    at = AppTest.from_file(APP, default_timeout=30)
    at.secrets["app_password"] = "s3cret"
    at.run()
    assert _locked(at) and "Human-robot" not in " ".join(t.value for t in at.title)
    for page in PAGES:                                   # a page opened directly is locked too
        direct = AppTest.from_file(APP, default_timeout=30)
        direct.secrets["app_password"] = "s3cret"
        direct.run()
        direct.switch_page(page).run()
        assert not direct.exception and _locked(direct), page
    at.text_input(key="hrc_password").input("wrong").run()
    assert _locked(at) and "not the password" in at.error[0].value
    at.text_input(key="hrc_password").input("s3cret").run()
    assert not at.exception and not _locked(at)
    at.switch_page("pages/4_Live_cell.py").run()         # it holds for the browser session
    assert not at.exception and at.button(key="live_start")


def test_the_environment_variable_sets_it_too(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "from-env")
    at = AppTest.from_file(APP, default_timeout=30).run()
    assert _locked(at)
    at.text_input(key="hrc_password").input("from-env").run()
    assert not _locked(at)
