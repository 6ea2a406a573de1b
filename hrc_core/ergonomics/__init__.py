"""Ergonomic risk of a person's tasks: joint angles to risk (thesis chapter 6).

The method, step by step (details and decisions in ``docs/ergonomics.md``):

1. Posture (crisp, Tables 6.1 and 6.2): each body part's two angles give a
   table cell ``(x score, y score)``; the cell's traffic light is its posture
   risk Low/Medium/High.
2. Load (fuzzy, Table 6.3): a scikit-fuzzy system combines the posture risk
   with the load in %MVC. Its class reproduces Table 6.3 exactly; near the
   15 % and 40 % thresholds it also gives graded degrees of Low/Medium/High.
3. Over the cycle (fuzzy, the five rules of §6.4.1): the time shares of the
   cycle time spent at each after-load risk (weighted by the degrees) feed a
   second scikit-fuzzy system whose strongest rule gives each body part's
   cumulative risk Low/Minor/Medium/High.
4. Per task, the worst body part gives the product's ``ergonomic_risk``.

Angles come either from an angles CSV (:func:`read_angles_csv`) or from
keypoints seen by three cameras (:func:`read_keypoints_csv`,
:func:`angles_from_keypoints`, eq. 6.1).

Pure functions: no Streamlit, no files, no network. The only project imports
are :mod:`hrc_core.errors` and :mod:`hrc_core.fuzzy_system`.

The modules, by job: :mod:`.names` (parts, levels, columns, the error),
:mod:`.records` (the data read and returned), :mod:`.tables` (crisp Tables
6.1-6.3), :mod:`.inference` (the fuzzy systems), :mod:`.assessment`,
:mod:`.reading` (the angles CSV), :mod:`.keypoints` (eq. 6.1) and
:mod:`.writing` (the CSV written). Their public names are all here:
``from hrc_core.ergonomics import assess``.
"""
from __future__ import annotations

from .names import (SIDES, PARTS, Level, LEVELS, LEVEL_VALUES, CumulativeLevel, CUMULATIVE_LEVELS,
                    CUMULATIVE_COLOURS, ANGLE_COLUMNS, ErgonomicsError)
from .records import PartInput, TaskRow, AfterLoad, PartRisk, TaskRisk, CumulativeRisk, Assessment
from .tables import shoulder_cell, elbow_cell, posture_level, part_cell, load_class, TABLE_6_3, crisp_after_load
from .inference import (LOAD_MEMBERSHIPS, RISK_MEMBERSHIPS, HIGH_SHARE_MEMBERSHIPS, HALF_MEMBERSHIPS,
                        CUMULATIVE_MEMBERSHIPS, RULE_LEVELS, after_load_many, after_load, cumulative_risks,
                        cumulative_risk)
from .assessment import worst, assess, task_levels
from .reading import (ANGLES_MAX_BYTES, ANGLES_MAX_ROWS, KEYPOINTS_MAX_BYTES, KEYPOINTS_MAX_ROWS, MAX_TASK_NAME,
                      rows_from_records, read_angles_csv)
from .keypoints import (VIEWS, JOINTS, KEYPOINTS, KEYPOINT_FIELDS, DEFAULT_FACING, keypoint_column, KeypointFrame,
                        angle_between, frame_angles, read_keypoints_csv, angles_from_keypoints)
from .writing import safe_cell, RISK_COLUMNS, risks_csv, CUMULATIVE_COLUMNS, cumulative_csv, angles_csv

__all__ = [
    "SIDES", "PARTS", "Level", "LEVELS", "LEVEL_VALUES", "CumulativeLevel", "CUMULATIVE_LEVELS",
    "CUMULATIVE_COLOURS", "ANGLE_COLUMNS", "ErgonomicsError", "PartInput", "TaskRow", "AfterLoad",
    "PartRisk", "TaskRisk", "CumulativeRisk", "Assessment", "shoulder_cell", "elbow_cell",
    "posture_level", "part_cell", "load_class", "TABLE_6_3", "crisp_after_load", "LOAD_MEMBERSHIPS",
    "RISK_MEMBERSHIPS", "HIGH_SHARE_MEMBERSHIPS", "HALF_MEMBERSHIPS", "CUMULATIVE_MEMBERSHIPS",
    "RULE_LEVELS", "after_load_many", "after_load", "cumulative_risks", "cumulative_risk", "worst",
    "assess", "task_levels", "ANGLES_MAX_BYTES", "ANGLES_MAX_ROWS", "KEYPOINTS_MAX_BYTES",
    "KEYPOINTS_MAX_ROWS", "MAX_TASK_NAME", "rows_from_records", "read_angles_csv", "VIEWS",
    "JOINTS", "KEYPOINTS", "KEYPOINT_FIELDS", "DEFAULT_FACING", "keypoint_column", "KeypointFrame",
    "angle_between", "frame_angles", "read_keypoints_csv", "angles_from_keypoints", "safe_cell",
    "RISK_COLUMNS", "risks_csv", "CUMULATIVE_COLUMNS", "cumulative_csv", "angles_csv",
]
