"""Tests of hrc_core.errors: a Problem names its row and column (SPEC §1, §6, §7), an InputError lists
every problem found, not only the first."""
from __future__ import annotations

import pickle

import pytest

from hrc_core.csvio import CsvError
from hrc_core.ergonomics.names import ErgonomicsError
from hrc_core.errors import InputError, Problem
from hrc_core.plan import PlanError
from hrc_core.product import ProductError
from hrc_core.saved_agents import AgentsError
from hrc_core.study_spec import StudyError


# ---------------------------------------------------------------- Problem
def test_a_problem_is_the_triple_id_column_message():
    # SPEC §7: ".problems lists (id, column, message)"
    p = Problem("3", "weight", "not a number")
    assert (p.id, p.column, p.message) == ("3", "weight", "not a number")
    assert tuple(p) == ("3", "weight", "not a number")
    row_id, column, message = p
    assert (row_id, column, message) == ("3", "weight", "not a number")


@pytest.mark.parametrize("problem, text", [
    # a row identifier (component id, task name) is quoted and called a row id
    (Problem("3", "weight", "not a number"), "row id '3', column 'weight': not a number"),
    (Problem("screw", "", "the row is too short"), "row id 'screw': the row is too short"),
    # a row without an identifier is "row N", said as it is
    (Problem("row 2", "", "3 values, but the header has 4 columns"),
     "row 2: 3 values, but the header has 4 columns"),
    (Problem("row 7", "duration", "must be > 0"), "row 7, column 'duration': must be > 0"),
    (Problem("attempt 4", "end", "before its start"), "attempt 4, column 'end': before its start"),
    # only the "row " / "attempt " prefixes (with their space) are plain; other ids are row ids
    (Problem("rowing", "task", "duplicate"), "row id 'rowing', column 'task': duplicate"),
    # "" id: the whole file; "" column: the whole row or file
    (Problem("", "duration", "the column is missing"), "column 'duration': the column is missing"),
    (Problem("", "", "the file is empty"), "the file is empty"),
])
def test_a_problem_says_where_then_what(problem, text):
    assert str(problem) == text


# ---------------------------------------------------------------- InputError
def test_an_input_error_is_a_value_error_listing_its_problems():
    problems = [Problem("3", "weight", "not a number"), Problem("2", "origin", "must be 0 or 1")]
    with pytest.raises(ValueError) as info:            # callers may catch it as a ValueError
        raise InputError(problems, "the product is not valid")
    err = info.value
    assert isinstance(err, InputError)
    assert err.problems == problems and err.title == "the product is not valid"


def test_one_problem_is_a_list_of_one():
    p = Problem("", "", "the file is empty")
    assert InputError(p).problems == [p]


def test_the_problems_are_a_copy_of_what_was_given():
    given = (Problem("a", "x", "m1"), Problem("b", "y", "m2"))     # any iterable of problems
    err = InputError(given)
    assert err.problems == list(given) and isinstance(err.problems, list)
    source = [Problem("a", "x", "m1")]
    err = InputError(source)
    source.append(Problem("b", "y", "m2"))
    assert len(err.problems) == 1


def test_the_report_is_the_title_the_count_then_one_problem_a_line():
    problems = [Problem("3", "weight", "not a number"), Problem("", "", "no origin")]
    err = InputError(problems, "the product is not valid")
    expected = ("the product is not valid: 2 problem(s)\n"
                "  - row id '3', column 'weight': not a number\n"
                "  - no origin")
    assert err.report() == expected
    assert str(err) == expected                      # the message is the report
    assert err.args == (expected,)


def test_the_default_title_is_bad_input():
    err = InputError(Problem("1", "x", "m"))
    assert err.title == "bad input"
    assert str(err).splitlines()[0] == "bad input: 1 problem(s)"


def test_the_report_is_cut_at_its_limit_and_says_how_many_more():
    problems = [Problem(f"row {i}", "c", f"m{i}") for i in range(1, 8)]
    lines = InputError(problems).report(limit=3).splitlines()
    assert lines[0] == "bad input: 7 problem(s)"                       # the count is of all of them
    assert lines[1:4] == ["  - row 1, column 'c': m1", "  - row 2, column 'c': m2", "  - row 3, column 'c': m3"]
    assert lines[4:] == ["  ... and 4 more"]


@pytest.mark.parametrize("n, shown, more", [(50, 50, None), (51, 50, "  ... and 1 more"), (120, 50, "  ... and 70 more")])
def test_the_message_lists_at_most_50_problems(n, shown, more):
    lines = str(InputError([Problem(f"row {i}", "", "bad") for i in range(1, n + 1)])).splitlines()
    assert lines[0] == f"bad input: {n} problem(s)"
    listed = [line for line in lines if line.startswith("  - ")]
    assert len(listed) == shown and listed[-1] == f"  - row {shown}: bad"
    assert (lines[-1] if more else None) == more
    assert len(lines) == 1 + shown + (1 if more else 0)


def test_subclasses_keep_problems_and_title():
    class ThingError(InputError):
        pass

    err = ThingError([Problem("7", "tool", "empty")], "the thing is not valid")
    assert isinstance(err, InputError) and err.problems == [Problem("7", "tool", "empty")]
    assert str(err) == "the thing is not valid: 1 problem(s)\n  - row id '7', column 'tool': empty"


def test_an_input_error_survives_pickling():
    # an error raised in a worker process (a study row, a training job) comes back pickled
    err = InputError([Problem("3", "weight", "not a number")], "the product is not valid")
    copy = pickle.loads(pickle.dumps(err))
    assert copy.problems == err.problems and copy.title == err.title
    assert str(copy) == str(err)


SUBCLASSES = [InputError, CsvError, ErgonomicsError, PlanError, ProductError, AgentsError, StudyError]


def test_every_input_error_class_of_hrc_core_is_in_the_pickling_test():
    # read from the source (importing every module would run the CLI's __main__ and need every extra)
    import ast
    from pathlib import Path

    import hrc_core
    bases = {}
    for path in Path(hrc_core.__file__).parent.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef):
                bases[node.name] = {b.id if isinstance(b, ast.Name) else getattr(b, "attr", "") for b in node.bases}
    found = {"InputError"}
    while grown := {name for name, of in bases.items() if of & found} - found:
        found |= grown
    assert found == {c.__name__ for c in SUBCLASSES}


@pytest.mark.parametrize("cls", SUBCLASSES, ids=lambda c: c.__name__)
@pytest.mark.parametrize("titled", [True, False], ids=["title", "default-title"])
def test_each_input_error_class_survives_pickling(cls, titled):
    problems = [Problem("3", "weight", "not a number"), Problem("", "", "no origin")]
    err = cls(problems, "a title") if titled else cls(problems)
    err.add_note("raised in a worker")
    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        copy = pickle.loads(pickle.dumps(err, protocol))
        assert type(copy) is cls
        assert copy.problems == problems and isinstance(copy.problems, list)
        assert copy.title == err.title and copy.title == ("a title" if titled else err.title)
        assert str(copy) == str(err) and copy.args == err.args and copy.report(1) == err.report(1)
        assert copy.__notes__ == ["raised in a worker"]


def test_pickling_keeps_the_message_as_it_was_raised():
    err = InputError([Problem("1", "x", "m")])
    err.problems.append(Problem("2", "y", "n"))           # changed after raising: the message is not recomputed
    copy = pickle.loads(pickle.dumps(err))
    assert copy.problems == err.problems and str(copy) == str(err)
