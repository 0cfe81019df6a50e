"""The task window: exact advancing on tolerance + hold, anchoring at activation, replanning."""

from __future__ import annotations

import numpy as np
import pytest

from htmpc.errors import ConfigError, InputError
from planner.architectures import HierarchicalTaskArchitecture, SingleTaskArchitecture
from planner.mission import Measurement
from planner.scenarios import delivery_headings, delivery_waypoints
from planner.window import WindowTracker

EE_1 = np.array([0.0, 2.0, 0.8])
BASE_1 = np.array([0.0, 1.2])


def _m(t: float, ee=(1.5, 0.17, 0.7), base=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> Measurement:
    return Measurement(t, np.array(ee, dtype=float), np.array(base, dtype=float), np.array(velocity, dtype=float))


@pytest.fixture()
def ht_window() -> WindowTracker:
    return WindowTracker(HierarchicalTaskArchitecture().mission(delivery_waypoints(rounds=1)), _m(0.0))


def test_window_shows_the_first_l_tasks(ht_window):
    assert [t.name for t in ht_window.tasks] == ["base_to_ee_1_1", "ee_1_1"]
    assert [t.kind for t in ht_window.tasks] == ["base", "ee"]
    assert ht_window.head == 0 and not ht_window.finished


def test_base_task_completes_on_entering_its_tolerance_and_not_before(ht_window):
    status = ht_window.update(_m(1.0, base=(0.0, 1.2 - 0.801, 0.0)))
    assert not status.advanced and status.head == 0
    assert status.head_error == pytest.approx(0.801)
    status = ht_window.update(_m(1.1, base=(0.0, 1.2 - 0.799, 0.0)))
    assert status.advanced and status.head == 1 and status.completed == 1
    assert status.window == ("ee_1_1", "base_to_ee_1_2")


def test_ee_task_completes_exactly_after_its_hold_time(ht_window):
    ht_window.update(_m(1.0, base=(0.0, 1.0, 0.0)))  # base task done; EE task is the head
    inside = EE_1 + np.array([0.0, 0.0, 0.019])
    times = np.round(np.arange(2.0, 3.2, 0.02), 10)
    statuses = [ht_window.update(_m(t, ee=inside, base=(0.0, 1.0, 0.0))) for t in times]
    advanced_at = [s.t for s in statuses if s.advanced]
    assert advanced_at == [pytest.approx(3.0)]  # inside from 2.0 s, hold 1.0 s
    before = [s for s in statuses if s.t < 3.0 - 1e-9]
    assert all(not s.advanced for s in before)
    assert before[-1].hold_elapsed == pytest.approx(0.98)


def test_leaving_the_tolerance_restarts_the_hold(ht_window):
    ht_window.update(_m(1.0, base=(0.0, 1.0, 0.0)))
    inside, outside = EE_1, EE_1 + np.array([0.021, 0.0, 0.0])
    for t, ee in [(2.0, inside), (2.9, inside), (2.95, outside), (3.0, inside), (3.5, inside), (3.99, inside)]:
        assert not ht_window.update(_m(t, ee=ee)).advanced
    assert ht_window.update(_m(4.0, ee=inside)).advanced


def test_task_entering_the_window_is_anchored_at_that_moment(ht_window):
    ht_window.update(_m(4.0, base=(0.1, 0.5, 0.0)))  # base 1 completes; base 2 enters the window at 4 s
    entering = ht_window.active[1]
    assert entering.spec.name == "base_to_ee_1_2" and entering.activated_at == 4.0
    ref = entering.task.reference
    np.testing.assert_allclose(ref.at(4.0), [0.1, 0.5])
    offset = np.array(entering.spec.position) - [0.1, 0.5]
    np.testing.assert_allclose(ref.at(6.0), [0.1, 0.5] + offset / np.linalg.norm(offset))  # 0.5 m/s for 2 s


def test_single_task_base_must_stop_before_the_window_advances():
    mission = SingleTaskArchitecture().mission(delivery_waypoints(rounds=1), delivery_headings(rounds=1))
    window = WindowTracker(mission, _m(0.0))
    assert [t.name for t in window.tasks] == ["base_to_ee_1_1"]
    at_pose = (0.0, 1.2 + 0.02, 0.01)
    assert not window.update(_m(5.0, base=at_pose, velocity=(0.05, 0.0, 0.0))).advanced
    assert not window.update(_m(5.1, base=at_pose, velocity=(0.0, 0.0, 0.011))).advanced
    assert not window.update(_m(5.2, base=(0.0, 1.2, 0.06))).advanced  # heading off
    status = window.update(_m(5.3, base=at_pose, velocity=(0.005, 0.0, 0.005)))
    assert status.advanced and status.window == ("ee_1_1",)
    # The base-frame EE target is placed with the base pose measured when the EE task became active.
    np.testing.assert_allclose(window.active[0].goal, [-0.8 * np.sin(0.01), 1.22 + 0.8 * np.cos(0.01), 0.8])


def test_finished_mission_keeps_holding_the_last_task():
    mission = HierarchicalTaskArchitecture().mission(delivery_waypoints(rounds=1)[:1])
    window = WindowTracker(mission, _m(0.0))
    window.update(_m(1.0, base=(0.0, 1.0, 0.0)))
    window.update(_m(2.0, ee=EE_1))
    status = window.update(_m(3.0, ee=EE_1))
    assert status.finished and status.completed == 2 and window.finished
    assert [t.name for t in window.tasks] == ["ee_1_1"]
    assert not window.update(_m(4.0, ee=EE_1)).advanced


def test_replan_reanchors_only_the_changed_active_tasks():
    ht = HierarchicalTaskArchitecture()
    mission = ht.mission(delivery_waypoints(rounds=1))
    window = WindowTracker(mission, _m(0.0))
    window.update(_m(3.0, base=(0.0, 0.5, 0.0)))  # window: [ee_1_1, base_to_ee_1_2 (anchored at 3 s)]
    untouched = window.active[0]

    # A future person moves: only stored, nothing active changes.
    assert window.replan(ht.retarget(mission, "ee_1_3", (-2.0, -2.0, 0.8)), _m(4.0)) == (4, 5)
    assert window.active[1].activated_at == 3.0

    # The next person moves while its base line runs: the line restarts from the base position, now.
    assert window.retarget(ht, "ee_1_2", (2.0, -2.0, 0.8), _m(5.0, base=(0.3, 0.4, 0.0))) == (2, 3)
    line = window.active[1]
    assert line.activated_at == 5.0 and line.spec == window.mission.tasks[2]
    np.testing.assert_allclose(line.spec.position, ht.base_target((2.0, -2.0, 0.8)))
    np.testing.assert_allclose(line.task.reference.at(5.0), [0.3, 0.4])
    assert window.active[0] is untouched
    assert window.mission.tasks[3].position == (2.0, -2.0, 0.8)


def test_replan_rejects_changes_to_completed_tasks_and_other_missions(ht_window):
    ht = HierarchicalTaskArchitecture()
    ht_window.update(_m(1.0, base=(0.0, 1.0, 0.0)))  # base_to_ee_1_1 completed
    with pytest.raises(ConfigError, match="already completed"):
        ht_window.replan(ht.retarget(ht_window.mission, "ee_1_1", (0.5, 2.0, 0.8)), _m(2.0))
    with pytest.raises(ConfigError, match="tasks"):
        ht_window.replan(ht.mission(delivery_waypoints(rounds=2)), _m(2.0))


def test_measurements_must_not_go_back_in_time(ht_window):
    ht_window.update(_m(2.0))
    with pytest.raises(InputError, match="before"):
        ht_window.update(_m(1.0))


def test_reanchor_restarts_the_active_tasks_at_the_new_state_and_the_hold(ht_window):
    ht_window.update(_m(1.0, base=(0.0, 1.0, 0.0)))  # base task done; the EE task is the head
    ht_window.update(_m(2.0, ee=EE_1, base=(0.0, 1.0, 0.0)))  # inside its tolerance, holding
    assert ht_window.update(_m(2.5, ee=EE_1, base=(0.0, 1.0, 0.0))).hold_elapsed == pytest.approx(0.5)
    reanchored = ht_window.reanchor(_m(3.0))  # a plant restart: the robot is back at the origin
    assert reanchored == (1, 2) and ht_window.head == 1
    line = ht_window.active[1].task.reference  # the next base line now starts at the origin, at t = 3 s
    np.testing.assert_allclose(line.sample(np.array([3.0]))[0], [0.0, 0.0], atol=1e-9)
    status = ht_window.update(_m(3.1, ee=EE_1))
    assert status.hold_elapsed == pytest.approx(0.0) and not status.advanced  # the hold starts again
    with pytest.raises(InputError, match="before the previous one"):
        ht_window.reanchor(_m(2.0))


def _event_mission():
    from planner.mission import Completion, EETarget, Mission

    return Mission((EETarget("hold", Completion(0.05, 0.0, event="ball taken"), (1.0, 0.0, 0.8)),
                    EETarget("after", Completion(0.05), (1.0, 0.5, 0.8))), 2, "events")


def test_a_task_held_until_an_event_completes_only_once_the_event_arrives():
    window = WindowTracker(_event_mission(), _m(0.0, ee=(1.0, 0.0, 0.8)))
    assert window.awaited_events == ("ball taken",)
    assert not window.update(_m(1.0, ee=(1.0, 0.0, 0.8))).advanced  # within tolerance, no event yet
    assert not window.notify_event("door open")  # nobody waits for it: ignored
    assert window.notify_event("ball taken")
    assert window.awaited_events == ()
    status = window.update(_m(2.0, ee=(1.0, 0.0, 0.8)))
    assert status.advanced and status.window == ("after",)
    assert not window.notify_event("ball taken")  # used up by the task that awaited it


def test_an_event_does_not_complete_a_task_out_of_its_tolerance():
    window = WindowTracker(_event_mission(), _m(0.0, ee=(0.0, 0.0, 0.8)))
    window.notify_event("ball taken")
    assert not window.update(_m(1.0, ee=(0.0, 0.0, 0.8))).advanced
    assert window.update(_m(2.0, ee=(1.0, 0.0, 0.8))).advanced


def test_completion_event_must_be_a_name():
    from planner.mission import Completion

    with pytest.raises(ConfigError, match="event"):
        Completion(0.05, event="  ")
