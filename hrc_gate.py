"""The app's optional shared password (hrc_core.dashboard.access): every page calls ``require_password()`` first.

Without a password configured it does nothing. With one, a browser session
that has not given it sees only the password field; a wrong guess waits a
second, so guessing is slow. Once given, it holds for the browser session.
"""
import os
import time

import streamlit as st

from hrc_core.dashboard import access

PASSED = "hrc_password_ok"
WRONG_GUESS_SECONDS = 1.0


def require_password() -> None:
    """Stop the page unless no password is set or this session has given it."""
    if st.session_state.get(PASSED):
        return
    expected = access.configured_password(st.secrets, os.environ)
    if expected is None:
        return
    st.title("HRC disassembly planner")
    given = st.text_input("Password", type="password", key="hrc_password",
                          help="This deployment is shared; ask whoever runs it for the password.")
    if given:
        if access.password_matches(given, expected):
            st.session_state[PASSED] = True
            st.rerun()
        time.sleep(WRONG_GUESS_SECONDS)
        st.error("That is not the password.")
    st.stop()
