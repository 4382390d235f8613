"""psm.typed_json.from_plain: dataclasses rebuilt from JSON, one-line errors naming the field."""

from __future__ import annotations

import dataclasses
import json

import pytest

from psm.typed_json import from_plain


@dataclasses.dataclass(frozen=True)
class Inner:
    rate_hz: float = 100.0
    axes: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if self.rate_hz <= 0:
            raise ValueError("rate_hz must be > 0")


@dataclasses.dataclass(frozen=True)
class Outer:
    inner: Inner = dataclasses.field(default_factory=Inner)
    names: tuple[str, ...] = ()
    limit: float | None = None
    table: dict[str, Inner] = dataclasses.field(default_factory=dict)


def test_round_trip_through_json_gives_the_same_value():
    value = Outer(Inner(12.5, (1.0, 2.0, 3.0)), ("a", "b"), 3.0, {"x": Inner()})
    plain = json.loads(json.dumps(dataclasses.asdict(value)))
    assert from_plain(Outer, plain, "outer") == value


def test_integers_for_float_fields_become_floats():
    got = from_plain(Outer, {"inner": {"rate_hz": 100}, "limit": 2}, "outer")
    assert type(got.inner.rate_hz) is float and type(got.limit) is float
    assert got == Outer(Inner(100.0), limit=2.0)


@pytest.mark.parametrize(("data", "message"), [
    ({"inner": {"rate": 1}}, r"outer\.inner: unknown field\(s\) \['rate'\]"),
    ({"inner": {"axes": [1, 2]}}, r"outer\.inner\.axes: expected 3 values, got 2"),
    ({"inner": {"rate_hz": -1}}, r"outer\.inner: rate_hz must be > 0"),
    ({"inner": 3}, r"outer\.inner: expected an object, got int"),
    ({"names": "ab"}, r"outer\.names: expected a list"),
])
def test_bad_data_is_one_error_naming_the_field(data, message):
    class Refused(ValueError):
        pass

    with pytest.raises(Refused, match=message):
        from_plain(Outer, data, "outer", error=Refused)
