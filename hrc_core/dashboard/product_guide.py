"""The shipped case studies and the Product page's guide to the product table.

The products a user can open (:data:`CASE_STUDIES`), how the feature columns make a component's difficulty,
every column in plain words (:data:`COLUMN_GUIDE`, :data:`COLUMN_HELP`) and how a task's time is worked out,
with one worked example on the current product (:func:`duration_example`).
"""
from __future__ import annotations

from pathlib import Path

from . import kpi_info
from ..product import CLASS_NAMES, DifficultyWeights, Product, Thresholds, difficulty_classes
from ..settings import CellSettings


DATA_DIR = Path(__file__).resolve().parents[2] / "data"
CASE_STUDIES = {
    "Electric meter (35 components, thesis Table 7.7)": "electric_meter.csv",
    "Hard disk drive (15 components, thesis Table 5.3)": "hard_disk_drive.csv",
    "Template: battery pack (5 components)": "template.csv",
}
"""The shipped products a user can open, by the label shown."""
SAMPLE = "Electric meter (35 components, thesis Table 7.7)"

DIFFICULTY_LINE = ("Difficulty = strength + weight + size + destructive + positioning + accessibility + "
                   "liaison_score × liaison_property × the component's number of connections; below 14.9 it is "
                   "Low, from 19 High, Medium between.")
"""How the feature columns make a component's difficulty, in one line (the model's defaults)."""

COLUMN_GUIDE: tuple[tuple[str, str, str, str], ...] = (
    # (column, what it is, scale, example)
    ("id", "The component's own id, unique in the table; other rows name it in connections and predecessors.",
     "a number or short text, no ';'", "7"),
    ("name", "What people call the component; shown on the pages, the Gantt's hover and the reports.",
     "text, optional", "battery cell"),
    ("strength", "Force needed to take the component off. Adds to its difficulty.",
     "a score ≥ 0; the shipped products use 1 (light) to 4 (hard)", "2"),
    ("weight", "How heavy the component is to handle. Adds to its difficulty.",
     "a score ≥ 0; shipped 0.5 to 4", "2.2"),
    ("size", "How large and awkward it is to handle. Adds to its difficulty.",
     "a score ≥ 0; shipped 1 to 4", "3.5"),
    ("positioning", "How precisely the tool must be placed. Adds to its difficulty.",
     "a score ≥ 0; shipped 1 (easy) to 5 (very precise)", "1.2"),
    ("accessibility", "How hard it is to reach. Adds to its difficulty.",
     "a score ≥ 0; shipped 1 (easy to reach) to 2", "1.6"),
    ("destructive", "Whether the component is taken off by breaking it. Adds 1 to its difficulty.",
     "1 (destructive) or 0", "0"),
    ("liaison_score", "The kind of joint holding it (snap fit, screw, glue...); it counts once per connection.",
     "a score ≥ 0; shipped 2 to 10, a harder joint more", "6"),
    ("liaison_property", "How hard that joint is to undo, multiplying the liaison score.",
     "from 1 to 2", "1.4"),
    ("hazardous", "Whether doing the task exposes a person to hazardous substances (the cobot is not exposed).",
     "1 (hazardous) or 0", "1"),
    ("ergonomic_risk", "The person's posture risk doing the task (the Ergonomics page can fill it in).",
     "Low, Medium or High (or 0, 0.5, 1)", "Medium"),
    ("human_feasibility", "Whether the person can do the task: below 1 they cannot; from 1 they can (1 to 5 "
     "is Medium, 5 and more High).", "a score ≥ 0; shipped 2 to 19", "12"),
    ("cobot_feasibility", "How well the cobot can do the task: below 1 it cannot; 1 to 5 is Medium (slower), "
     "5 and more High. The cobot cannot complete a task of High difficulty.", "a score ≥ 0; shipped 0 to 19",
     "4"),
    ("tool", "The one tool the task needs; the person loses time changing tools.", "a number or short text", "3"),
    ("connections", "The ids of the components it touches (the liaison graph), both ways.",
     "ids joined by ';'", "1;3"),
    ("origin", "The base component, removed last (level 1). Exactly one row has 1.", "1 or 0", "0"),
    ("predecessors", "Optional: the ids that must be off first. Any filled row switches the levels off and "
     "these lists decide the order.", "ids joined by ';', optional", "2;4"),
    ("human_time", "Optional, with cobot_time: the person's nominal time for the task, in seconds. The plan's "
     "time is this times the factor of the task's difficulty and the person's skill (1, 2 or 3; see the line "
     "below the guide).", "seconds > 0", "120"),
    ("cobot_time", "Optional, with human_time: the cobot's nominal time for the task, in seconds, times the "
     "factor of the difficulty and the cobot's feasibility (1, 2 or 3).", "seconds > 0", "150"),
)
"""The Product page's column guide: every column of the product table in plain words, with its scale and an
example (the ranges are those of the products shipped in data/)."""

COLUMN_HELP = {c: f"{what} Scale: {scale}. Example: {example}." for c, what, scale, example in COLUMN_GUIDE}
"""The editor's help text of each column (the guide's row in one sentence)."""

TIME_FACTORS_LINE = (
    "How a task's time is worked out: its difficulty class (Low, Medium or High, from the feature columns) and "
    "who does it give a factor: the person takes 1, 2 or 3 (skill medium: Low 1, Medium 2, High 3; skill "
    "acceptable: 2, 3, 3; skill high: always 1), the cobot 1 or 2 at High feasibility and 2 or 3 at Medium "
    "(Low or Medium difficulty). Without task times that factor is the time, in the model's time units. "
    "With human_time and cobot_time the time is the factor × the nominal time, in seconds.")
"""The one line on how durations come from difficulty, skill and the nominal times (SPEC 2.2, 2.3)."""


def duration_example(product: Product | None, skill: str = "medium") -> str | None:
    """One worked example of :data:`TIME_FACTORS_LINE` on ``product``, for a person of ``skill``: the first
    component whose factor is above 1 (so that the multiplication shows), else the first; None without a
    product.

    ``Example: the person (skill medium) takes 3 × 120 s = 360 s for 7 motherboard (High difficulty).``
    """
    if product is None or not product.n:
        return None
    from ..outcomes import outcome_tables       # the simulator's own tables: the example is what a plan does
    human, _ = outcome_tables(product, CellSettings(skill=skill))
    classes = difficulty_classes(product, DifficultyWeights(), Thresholds())
    done = [i for i in range(product.n) if human.completed[i]]
    if not done:
        return None
    i = next((i for i in done if human.units[i] > 1), done[0])
    c, units = product.components[i], human.units[i]
    from .markdown import md                    # shown as Markdown: the product's words stay text
    what = md(f"{c.id} {c.name}".strip() if c.name else c.id)
    cls = CLASS_NAMES[classes[i]]
    if product.has_nominal_times:
        return (f"Example: the person (skill {skill}) takes {kpi_info.number(units)} × "
                f"{kpi_info.number(c.human_time)} s = {kpi_info.number(units * c.human_time)} s for {what} "
                f"({cls} difficulty, human_time {kpi_info.number(c.human_time)}).")
    return (f"Example: the person (skill {skill}) takes {kpi_info.count(units, 'time units')} for {what} "
            f"({cls} difficulty); this product gives no task times.")
