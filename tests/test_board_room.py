"""The simulated room of `board-sim --room` on the virtual board's room hook: advance(seconds,
power_fraction) in 50-ms pieces gives Eq. 1 for the hour, None is the AC's own thermostat holding
its set point, and Tout changes at the clock hour."""

import datetime as dt
from zoneinfo import ZoneInfo

import pytest

from alm_sheet.board.room import RoomModel, RoomParams
from alm_sheet.thermal import next_temperature_f

TZ = ZoneInfo("America/Chicago")
START = dt.datetime(2023, 8, 15, 6, tzinfo=TZ)


def test_pieces_of_an_hour_at_a_power_fraction_are_eq_1():
    room = RoomModel(RoomParams(0.8, -1.1, p_max_kw=20.0), lambda hour: 90.0, START, 74.0)
    for _ in range(120):  # 30 board seconds each (50 ms at --speed 600)
        room.advance(30.0, 0.5)
    assert room.read_f() == pytest.approx(next_temperature_f(74.0, 90.0, 10.0, 0.8, -1.1), abs=1e-9)
    assert room.energy_kwh == pytest.approx(10.0)
    assert room.now == START + dt.timedelta(hours=1)


def test_none_is_the_acs_own_thermostat_holding_its_set_point():
    room = RoomModel(RoomParams(0.8, -1.5, p_max_kw=20.0, t_set_f=72.0), lambda hour: 90.0, START, 72.0)
    for _ in range(60):
        room.advance(60.0, None)
    assert room.read_f() == pytest.approx(72.0)
    assert room.energy_kwh == pytest.approx((90.0 - 72.0) / 1.5)  # the steady power, 12 kW for an hour
    # Too hot for the unit: the thermostat runs flat out (Pmax), the room stays above the set point.
    hot = RoomModel(RoomParams(0.8, -1.5, p_max_kw=20.0, t_set_f=72.0), lambda hour: 110.0, START, 72.0)
    hot.advance(3600.0, None)
    assert hot.read_f() == pytest.approx(next_temperature_f(72.0, 110.0, 20.0, 0.8, -1.5))


def test_a_span_across_the_hour_uses_each_hours_outdoor_temperature_and_says_so():
    t_out = {6: 90.0, 7: 100.0}
    lines = []
    room = RoomModel(RoomParams(0.8, -1.5, p_max_kw=20.0), lambda hour: t_out[hour.astimezone(TZ).hour], START,
                     74.0, on_hour=lines.append)
    room.advance(1800.0, 0.0)
    room.advance(3600.0, 1.0)  # 06:30..07:30
    a = next_temperature_f(74.0, 90.0, 0.0, 0.8 ** 0.5, -1.5)
    b = next_temperature_f(a, 90.0, 20.0, 0.8 ** 0.5, -1.5)
    c = next_temperature_f(b, 100.0, 20.0, 0.8 ** 0.5, -1.5)
    assert room.read_f() == pytest.approx(c)
    assert lines == [f"room 2023-08-15 07:00:00 {b:.2f} °F; the hour before: 10.00 kWh (board)"]
    with pytest.raises(ValueError, match="room gamma must be < 0"):
        RoomModel(RoomParams(0.8, 0.5), lambda hour: 90.0, START)
