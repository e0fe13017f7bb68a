"""The 'why outside the zone' texts name the real cause: pre-cooling before hours the unit cannot
keep, a warm or cold start, a room still recovering; the hard-mode error groups hours of one cause."""

from pathlib import Path

import pytest

from alm_sheet.errors import InfeasibleError
from alm_sheet.plan import make_plan
from alm_sheet.workbook import read_workbook

HOT = Path(__file__).resolve().parents[1] / "samples" / "ercot_houston_2023-08-15_hot.xlsx"


@pytest.fixture(scope="module")
def hot():
    settings, hourly, _ = read_workbook(HOT)
    return settings, hourly


def test_precooling_below_the_zone_is_explained_as_such(hot):
    settings, hourly = hot
    plan = make_plan(settings.with_values(p_max_kw=15), hourly)
    note = plan.notes[10]
    assert note.startswith("hour 10 (2023-08-15 10:00): 0.30 °F below 70 °F")
    assert "pre-cool" in note and "hours 15 to 21" in note and "pays more" not in note
    # Hour 20: Pmax could hold 75 °F at Tout 96.1 °F; the room is still warm from the hours before.
    assert "still cooling down" in plan.notes[20] and "Tout" not in plan.notes[20]
    assert "needs more than Pmax 15 kW" in plan.notes[17]


def test_a_warm_start_is_the_cause_not_the_outdoor_temperature(hot):
    settings, hourly = hot
    with pytest.raises(InfeasibleError) as err:
        make_plan(settings.with_values(t_initial_f=80, comfort_mode="hard"), hourly)
    text = str(err.value)
    assert "80 °F" in text and "t_initial_f" in text and "needs more than Pmax" not in text
    plan = make_plan(settings.with_values(t_initial_f=65), hourly)
    assert "65 °F" in plan.notes[0] and "too cold outside" not in plan.notes[0]


def test_the_hard_mode_error_groups_hours_of_one_cause(hot):
    settings, hourly = hot
    with pytest.raises(InfeasibleError) as err:
        make_plan(settings.with_values(p_max_kw=15, comfort_mode="hard"), hourly)
    text = str(err.value)
    assert text.count("needs more than Pmax") == 1, text
    assert "hours 15 to 19 (2023-08-15 15:00 to 19:00): Tout up to 104 °F needs more than Pmax 15 kW" in text
    assert "pre-cool" not in text  # hour 10 is a consequence, not a cause
