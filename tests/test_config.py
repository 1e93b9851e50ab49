from dataclasses import dataclass

import pytest

from lagless.config import apply_overrides, as_dict, check, describe, group, param
from lagless.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    gain: float = param(2.0, "N/m", "a gain", low=0.0)

    def __post_init__(self) -> None:
        check(self)


@dataclass(frozen=True)
class Outer:
    delay: float = param(0.0, "s", "round-trip delay", low=0.0, high=10.0)
    count: int = param(3, "-", "a count", low=1)
    mode: str = param("a", "-", "a mode", choices=("a", "b"))
    flag: bool = param(False, "-", "a flag")
    inner: Inner = group(Inner)

    def __post_init__(self) -> None:
        check(self)


def test_describe_lists_every_parameter_with_unit():
    infos = {i.name: i for i in describe(Outer())}
    assert list(infos) == ["delay", "count", "mode", "flag", "inner.gain"]
    assert infos["delay"].unit == "s" and infos["delay"].valid == "0 .. 10"
    assert infos["mode"].valid == "one of a, b"
    assert infos["inner.gain"].default == 2.0


def test_overrides_parse_and_validate():
    c = apply_overrides(Outer(), ["delay=0.5", "count=4", "mode=b", "flag=true", "inner.gain=7"])
    assert (c.delay, c.count, c.mode, c.flag, c.inner.gain) == (0.5, 4, "b", True, 7.0)
    assert as_dict(c)["inner"] == {"gain": 7.0}


@pytest.mark.parametrize(
    ("item", "match"),
    [
        ("delay=-1", "below its minimum"),
        ("delay=11", "above its maximum"),
        ("delay=abc", "must be a number"),
        ("delay=nan", "finite"),
        ("count=2.5", "whole number"),
        ("mode=c", "choose one of: a, b"),
        ("flag=maybe", "true or false"),
        ("nope=1", "valid parameters: delay, count, mode, flag, inner.gain"),
        ("inner.nope=1", "unknown parameter 'inner.nope'"),
        ("delay", "NAME=VALUE"),
        ("inner.gain=-1", "inner.gain=-1 N/m is below its minimum"),
    ],
)
def test_bad_overrides_are_refused(item, match):
    with pytest.raises(ConfigError, match=match):
        apply_overrides(Outer(), [item])
