"""Capabilities are declared (runtime-checkable Protocols) and asked with ``declares``: a
controller's class declares what it implements (as ``isinstance`` says of its instances);
an attribute set on one instance declares nothing."""

from mmtrack.sim.controller import SeesObstacles, Stops, declares


class _Sees:
    def add_obstacle(self, obstacle: object) -> None:
        pass


class _Blind:
    pass


class _StopsByAttribute:
    """``stopped_at`` set on the instance, not the class: not declared."""

    def __init__(self, has: bool) -> None:
        if has:
            self.stopped_at = None


def test_declares_is_what_the_class_implements():
    for _ in range(2):  # the second round from the memo
        assert declares(_Sees(), SeesObstacles) and not declares(_Blind(), SeesObstacles)
        assert isinstance(_StopsByAttribute(True), Stops)  # a Protocol's structural check
        assert not declares(_StopsByAttribute(True), Stops)  # not a declaration


def test_every_controller_and_layer_declares_what_isinstance_sees():
    """For mmtrack's own controllers and layers the class-level answer is isinstance's."""
    import mmtrack.sim.controller as capabilities
    from mmtrack.jobs.simulate import load_simulate_config, make_controller, scenario_path
    from mmtrack.model.robot import load_robot
    from mmtrack.sim.scenario import load_scenarios

    robot = load_robot()
    scenario = load_scenarios([scenario_path("realistic")])  # every layer: delay, filters
    kinds = [
        getattr(capabilities, name)
        for name in ("SeesObstacles", "SeesPart", "CarriesPayload", "Stops", "StopsOnRequest")
    ]
    for name in ("ltv_mpc", "classical", "nmpc_rti"):
        layer = make_controller(robot, load_simulate_config(None, name, []), scenario)
        while layer is not None:
            for kind in kinds:
                assert declares(layer, kind) == isinstance(layer, kind), (type(layer), kind)
            layer = getattr(layer, "_controller", None)


def test_steady_state_gains_are_the_same_when_remembered():
    import numpy as np

    from mmtrack.control.layers.state_filter import steady_state_gains

    args = (np.array([1e-3, 2e-3]), np.array([1e-3, 1e-3]), np.array([5e-3, 0.0]))
    first = steady_state_gains(*args)
    first[0][0, 0] = 99.0  # a caller's copy: the memo is not changed through it
    again = steady_state_gains(*args)
    assert again[0][0, 0] != 99.0
    np.testing.assert_array_equal(again[0], steady_state_gains(*args)[0])
