"""The optional shared password of the whole app: where it is set, and how a guess is checked.

A deployment that others can reach (``--server.address 0.0.0.0``) sets one
password for everyone who may use the app: ``app_password`` in Streamlit's
secrets (``.streamlit/secrets.toml``, never committed) or the environment
variable ``HRC_APP_PASSWORD``; the environment wins. Unset or empty: no
password (a single machine, a trusted network). Pure Python: the gate that
asks for it is ``hrc_gate.py`` beside ``app.py``.
"""
from __future__ import annotations

import hmac
from typing import Mapping

ENV_VAR = "HRC_APP_PASSWORD"
SECRET_KEY = "app_password"


def configured_password(secrets: Mapping | None, environ: Mapping[str, str]) -> str | None:
    """The password the app asks for, or None when there is none."""
    value = environ.get(ENV_VAR, "")
    if not value and secrets is not None:
        try:
            value = str(secrets.get(SECRET_KEY, "") or "")
        except Exception:  # noqa: BLE001 - no secrets file: no password from it
            value = ""
    return value or None


def password_matches(given: str, expected: str) -> bool:
    """Whether ``given`` is the password, compared in constant time."""
    return hmac.compare_digest(str(given).encode("utf-8"), str(expected).encode("utf-8"))
