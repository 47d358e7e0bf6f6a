"""Strict config loading."""

from dataclasses import dataclass, field

import pytest

from mmtrack.config import apply_overrides, from_dict, to_dict
from mmtrack.errors import ConfigError
from mmtrack.jobs.plan import PlanJobConfig, load_plan_config


@dataclass(frozen=True)
class Inner:
    a: float = 1.0
    b: tuple[float, ...] = (1.0, 2.0)


@dataclass(frozen=True)
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    flag: bool = False


def test_from_dict_nested_and_types():
    cfg = from_dict(Outer, {"inner": {"a": 3, "b": [4, 5, 6]}, "flag": True})
    assert cfg.inner.a == 3.0 and cfg.inner.b == (4.0, 5.0, 6.0) and cfg.flag


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"inner": {"c": 1}}, "unknown config key 'inner.c'"),
        ({"flag": "yes"}, "flag: expected true/false"),
        ({"inner": {"a": "fast"}}, "inner.a: expected a number"),
        ({"inner": 3}, "inner: expected a mapping"),
    ],
)
def test_from_dict_rejects(data, message):
    with pytest.raises(ConfigError, match=message):
        from_dict(Outer, data)


def test_overrides_parse_yaml_values():
    data = apply_overrides({"inner": {"a": 1}}, ["inner.a=2.5", "inner.b=[1, 2]", "name=y"])
    assert from_dict(Outer, data) == Outer("y", Inner(2.5, (1.0, 2.0)))
    with pytest.raises(ConfigError, match=r"key\.path=value"):
        apply_overrides({}, ["novalue"])


def test_shipped_plan_config_equals_defaults():
    assert load_plan_config(None, []) == PlanJobConfig()
    assert to_dict(PlanJobConfig())["retime"]["gridpoints"] == 1000
