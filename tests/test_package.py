"""hrc_core/__init__.py: the SPEC §7 names load on first use, and starts that do not need
torch, OR-Tools, plotly or scikit-fuzzy do not load them (each checked in a fresh process)."""
from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import hrc_core
from conftest import DATA

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("torch", "ortools", "plotly", "skfuzzy")


def test_every_public_name_has_one_home_and_resolves():
    assert set(hrc_core.__all__) == set(hrc_core._HOMES) and len(hrc_core.__all__) == len(set(hrc_core.__all__))
    for name in hrc_core.__all__:
        module = importlib.import_module(f"hrc_core.{hrc_core._HOMES[name]}")
        assert getattr(hrc_core, name) is getattr(module, name)
    assert set(hrc_core.__all__) <= set(dir(hrc_core))


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no_such_name"):
        hrc_core.no_such_name  # noqa: B018


def _loaded_after(code: str) -> list[str]:
    """The heavy modules in sys.modules after running ``code`` in a fresh interpreter."""
    probe = code + f"\nimport json, sys; print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", probe], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_validate_and_product_import_leave_the_heavy_frameworks_out():
    code = (f"import hrc_core.product\n"
            f"import sys\n"
            f"first = [m for m in {HEAVY!r} if m in sys.modules]\n"
            f"assert first == [], first\n"
            f"from hrc_core.cli import main\n"
            f"assert main(['validate', {str(DATA / 'electric_meter.csv')!r}]) == 0\n")
    assert _loaded_after(code) == []


def test_the_services_of_every_page_import_without_torch():
    # what the pages import at their first load; training, saving and loading import torch when used
    code = ("import hrc_core.dashboard.app_state, hrc_core.dashboard.jobs, hrc_core.dashboard.live, "
            "hrc_core.dashboard.report, hrc_core.store, hrc_core.training")
    assert "torch" not in _loaded_after(code)


def test_torch_comes_with_the_first_agent():
    code = ("import sys\nfrom hrc_core.agents import DQNAgent\nassert 'torch' not in sys.modules\n"
            "DQNAgent(3, 2)")
    assert "torch" in _loaded_after(code)


def test_the_exact_planner_does_not_import_the_policies_that_solve_it():
    """Issue 23: data flows one way, policies -> exact -> base_policies (no import circle)."""
    import ast
    for path in [ROOT / "hrc_core" / "base_policies.py", *sorted((ROOT / "hrc_core" / "exact").glob("*.py"))]:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
        assert not {m for m in imported if m.split(".")[-1] in ("policies", "dispatch", "training", "planning")}, path


MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 80
"""Issue 23's house rules: a module a newcomer can read through, a function that fits on a screen."""


def test_no_module_over_600_lines_and_no_function_over_80():
    import ast
    too_long = []
    for path in sorted((ROOT / "hrc_core").rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        name = path.relative_to(ROOT).as_posix()
        if text.count("\n") > MAX_MODULE_LINES:
            too_long.append(f"{name}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    too_long.append(f"{name}: {node.name} {n} lines")
    assert too_long == []
