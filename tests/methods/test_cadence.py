"""methods.cadence: the refit schedule MVR, VLM-RM, RoboCLIP and FuRL share."""

import pytest

from methods.cadence import RefitCadence


def test_refits_fall_due_every_interval_and_a_late_boundary_refits_once():
    c = RefitCadence(100)
    assert [s for s in (0, 50, 99, 100, 101, 199, 200) if c.due(s)] == [100, 200]
    assert c.next_step == 300
    assert c.due(750) and c.next_step == 800  # five due steps passed: one refit, the next after 750
    assert not c.due(799)


def test_the_schedule_checkpoints_as_one_integer():
    a, b = RefitCadence(10), RefitCadence(10)
    a.due(35)
    b.load_state_dict(a.state_dict())
    assert [b.due(s) for s in (39, 40)] == [False, True] and b.state_dict() == 50


def test_a_cadence_needs_a_positive_interval():
    with pytest.raises(ValueError, match="every >= 1 step, got 0"):
        RefitCadence(0)


def test_every_method_that_refits_declares_its_cadence():
    from methods import METHODS

    declared = {}
    for name in METHODS.names():
        cls = METHODS.info(name).cls
        declared[name] = "cadence" in getattr(cls, "__annotations__", {})
    assert {n for n, d in declared.items() if d} >= {"mvr", "vlm-rm", "roboclip", "furl"}

