"""The dashboard's entry page (placeholder until the dashboard issue lands)."""
import streamlit as st

import hrc_core

st.set_page_config(page_title="HRC disassembly planner", layout="wide")
st.title("Human-robot collaborative disassembly planner")
product = hrc_core.load_product("data/electric_meter.csv")
st.write(f"Sample product: **{product.name}**, {product.n} components.")
st.info("The dashboard (product editor, training, plan download) is not built yet; "
        "use the command line: `python -m hrc_core simulate data/electric_meter.csv --out plan.json`.")
