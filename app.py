"""The dashboard's start page. The other pages are in pages/ (Streamlit's pages-folder convention).

Run it with ``streamlit run app.py``. Each page keeps its session's data in
one :class:`hrc_core.dashboard.app_state.AppState` under ``st.session_state["hrc"]``.
"""
import streamlit as st

import page_session
from hrc_gate import require_password

from hrc_core.dashboard.app_state import AppState
from hrc_core.dashboard.markdown import md

st.set_page_config(page_title="HRC disassembly planner", layout="wide")
require_password()
state: AppState = page_session.state()

st.title("Human-robot collaborative disassembly planner")
st.markdown(
    "One person and one cobot take a product apart side by side. This planner learns who should "
    "take which component next, so that the cell is fast, keeps parts in good shape, uses little "
    "cobot energy and keeps the person safe."
)
st.markdown(
    "1. **Product**: open a case study or upload your product table (CSV), edit it, check it.\n"
    "2. **Plan**: say how much the economic, social and environmental pillars matter, train, and "
    "download the plan, a report and the trained agents.\n"
    "3. **History**: every finished run is kept; reopen, compare or delete runs.\n"
    "4. **Live cell**: the trained agents (or the copilot) allocate tasks in a running cell, as they finish or fail.\n"
    "5. **Ergonomics**: turn the person's joint angles per task into the product's ergonomic risk column.\n"
    "6. **Trade-offs**: run every combination of the pillar weights and pick one from the Pareto front."
)
p = state.product.product
if p is not None:
    st.info(f"Current product: **{md(p.name)}**, {p.n} components, {max(p.levels)} levels "
            f"({md(state.product.source)}).")
c1, c2, c3, c4, c5, c6 = st.columns(6)
c1.page_link("pages/1_Product.py", label="Product", icon=":material/table_chart:")
c2.page_link("pages/2_Plan.py", label="Plan", icon=":material/play_circle:")
c3.page_link("pages/3_History.py", label="History", icon=":material/history:")
c4.page_link("pages/4_Live_cell.py", label="Live cell", icon=":material/precision_manufacturing:")
c5.page_link("pages/5_Ergonomics.py", label="Ergonomics", icon=":material/accessibility:")
c6.page_link("pages/6_Trade_offs.py", label="Trade-offs", icon=":material/scatter_plot:")
