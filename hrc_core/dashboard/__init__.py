"""The dashboard's service layer: everything the Streamlit pages use, none of it Streamlit.

The pages (``app.py``, ``pages/``, ``page_session.py``, ``hrc_gate.py``)
call these modules; the model below (``hrc_core.product``, ``cell``,
``plan``, ``training``, ``exact``, ``dispatch``, ``study`` ...) never imports
them. By room:

* a session's state: :mod:`.app_state` (product slot, Plan inputs, tables, KPI
  cards), :mod:`.browser_session` (a browser's work kept in the store),
  :mod:`.live` (a live cell session on the floor);
* work in the background: :mod:`.jobs` (training, the plans beside the
  learned one), :mod:`.job_registry` (the running jobs, one per browser),
  :mod:`.study_job` (the Trade-offs page's study in a child process);
* what people see: :mod:`.plots` (every plan, product and live-cell figure),
  :mod:`.study_plots` (a study table's figures), :mod:`.report` (the HTML
  report), :mod:`.kpi_info` (the KPIs' labels, units, help and order: their one
  home), :mod:`.recommend` (the method to use, from the committed robustness
  figures), :mod:`.markdown` (data shown as its characters);
* the gate: :mod:`.access` (the optional shared password).

The run history (:mod:`hrc_core.store`) stays beside the model: the CLI and
studies write to it too. Nothing is imported here, so importing one module
loads only what it needs.
"""
