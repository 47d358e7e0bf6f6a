"""Strict config loading (pydantic models): types, unknown keys, NaN/inf, error paths, schemas."""

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import Field

from mmtrack.config import ConfigModel, apply_overrides, from_dict, json_schema, to_dict
from mmtrack.errors import ConfigError
from mmtrack.jobs.plan import PlanJobConfig, load_plan_config
from mmtrack.jobs.simulate import SimulateConfig, load_simulate_config


class Inner(ConfigModel):
    a: float = 1.0
    b: tuple[float, ...] = (1.0, 2.0)


class Outer(ConfigModel):
    name: str = "x"
    inner: Inner = Field(default_factory=Inner)
    flag: bool = False
    count: int = 1


def test_from_dict_nested_and_types():
    cfg = from_dict(Outer, {"inner": {"a": 3, "b": [4, 5, 6]}, "flag": True})
    assert cfg.inner.a == 3.0 and cfg.inner.b == (4.0, 5.0, 6.0) and cfg.flag


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"inner": {"c": 1}}, r"unknown config key 'inner.c' \(allowed: a, b\)"),
        ({"flag": "yes"}, "flag: Input should be a valid boolean, got 'yes'"),
        ({"inner": {"a": "fast"}}, "inner.a: Input should be a valid number"),
        ({"inner": 3}, "inner: Input should be"),
        ({"inner": {"a": float("nan")}}, "inner.a: Input should be a finite number"),
        ({"inner": {"b": [1.0, float("inf")]}}, r"inner.b.1: Input should be a finite number"),
        ({"count": True}, "count: Input should be a valid integer"),
        ({"count": 2.5}, "count: Input should be a valid integer"),
        ({"count": "3"}, "count: Input should be a valid integer"),
    ],
)
def test_from_dict_rejects(data, message):
    with pytest.raises(ConfigError, match=message):
        from_dict(Outer, data)


def test_overrides_parse_yaml_values():
    data = apply_overrides({"inner": {"a": 1}}, ["inner.a=2.5", "inner.b=[1, 2]", "name=y"])
    assert from_dict(Outer, data) == Outer(name="y", inner=Inner(a=2.5, b=(1.0, 2.0)))
    with pytest.raises(ConfigError, match=r"key\.path=value"):
        apply_overrides({}, ["novalue"])


def test_shipped_configs_equal_their_defaults_where_they_should():
    assert load_plan_config(None, []) == PlanJobConfig()
    assert to_dict(PlanJobConfig())["retime"]["gridpoints"] == 1000
    assert load_simulate_config(None, None, []).mpc.horizon == 40


def test_value_errors_name_the_section():
    with pytest.raises(ConfigError, match="mpc: weight_growth must be >= 1"):
        load_simulate_config(None, None, ["mpc.weight_growth=0.9"])
    with pytest.raises(ConfigError, match=r"unknown config key 'mpc\.weights\.torqu'"):
        load_simulate_config(None, None, ["mpc.weights.torqu=1"])


def test_json_schema_refuses_unknown_keys_and_knows_defaults():
    schema = json_schema(SimulateConfig, "simulate")
    assert schema["additionalProperties"] is False
    mpc = schema["$defs"]["MPCConfig"]
    assert mpc["additionalProperties"] is False and mpc["properties"]["horizon"]["default"] == 40
    json.dumps(schema)  # serializable as shipped


@given(st.floats(allow_nan=True, allow_infinity=True) | st.integers() | st.text() | st.booleans())
def test_any_value_is_taken_or_refused_cleanly(value):
    """Whatever a user writes for a number, the result is a config or a ConfigError."""
    try:
        cfg = from_dict(Outer, {"inner": {"a": value}})
    except ConfigError:
        return
    assert isinstance(cfg.inner.a, float) and cfg.inner.a == cfg.inner.a  # finite, a float
