"""hrc_core/setting_words.py: the words beside a setting live in the field's own metadata."""
import ast
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from hrc_core.dashboard.plan_inputs import SETTING_HELP, SETTING_LABELS
from hrc_core.setting_words import for_people, people_words
from hrc_core.settings import CellSettings
from hrc_core.training import TrainingSettings

ROOT = Path(__file__).resolve().parent.parent


def test_people_words_reads_only_the_marked_fields_in_order():
    @dataclass
    class A:
        shown: int = field(default=1, metadata=for_people("Shown", "A setting a person sets."))
        hidden: int = 2
        also: str = field(default="x", metadata=for_people("Also", "Another one."))

    labels, helps = people_words(A)
    assert list(labels) == ["shown", "also"] and labels["also"] == "Also"
    assert helps == {"shown": "A setting a person sets.", "also": "Another one."}


def test_a_setting_for_people_needs_both_words_and_one_name():
    with pytest.raises(ValueError, match="label and a help text"):
        for_people("Seed", "")

    @dataclass
    class B:
        seed: int = field(default=0, metadata=for_people("Seed", "x"))

    @dataclass
    class C:
        seed: int = field(default=0, metadata=for_people("Seed again", "y"))

    with pytest.raises(ValueError, match="'seed'"):
        people_words(B, C)


def test_the_plan_page_shows_exactly_the_settings_marked_for_people():
    """Every ``L["..."]``/``H["..."]`` the Plan page reads is a marked field, and every marked field is on it."""
    tree = ast.parse((ROOT / "pages" / "2_Plan.py").read_text())
    used = {n.slice.value for n in ast.walk(tree)
            if isinstance(n, ast.Subscript) and isinstance(n.value, ast.Name) and n.value.id in ("L", "H")
            and isinstance(n.slice, ast.Constant)}
    assert used == set(SETTING_LABELS) == set(SETTING_HELP)
    marked = {f for f in SETTING_LABELS}
    assert marked <= {f.name for f in CellSettings.__dataclass_fields__.values()} | set(
        TrainingSettings.__dataclass_fields__)


def test_the_grouped_knobs_a_study_varies_carry_no_words_for_people():
    assert not {"selection", "anchoring", "lookahead", "human", "cobot"} & set(SETTING_LABELS)
    assert all(len(h) > 20 and "§" not in h and "ε" not in h for h in SETTING_HELP.values())
