"""Key layout of htmpc_stack.keys: exact strings, validation, wildcards, and no hand-written keys."""

from pathlib import Path

import pytest
import zenoh

from htmpc_stack.keys import NAME_RULE, PREFIX, Keys

KEYS = Keys("mm1")

# The layout, written out once: the contract other processes and recordings rely on.
LAYOUT = {
    KEYS.state_arm_joints: "htmpc/@v1/mm1/state/arm/joints",
    KEYS.state_base_odom: "htmpc/@v1/mm1/state/base/odom",
    KEYS.state_base_pose: "htmpc/@v1/mm1/state/base/pose",
    KEYS.state_epoch("simplant"): "htmpc/@v1/mm1/state/epoch/simplant",
    KEYS.mocap_body("person1"): "htmpc/@v1/mm1/mocap/bodies/person1",
    KEYS.cmd_arm_joint_velocity: "htmpc/@v1/mm1/cmd/arm/joint_velocity",
    KEYS.cmd_base_twist: "htmpc/@v1/mm1/cmd/base/twist",
    KEYS.plan_tasks: "htmpc/@v1/mm1/plan/tasks",
    KEYS.plan_progress: "htmpc/@v1/mm1/plan/progress",
    KEYS.plan_instruction: "htmpc/@v1/mm1/plan/instruction",
    KEYS.plan_announcement: "htmpc/@v1/mm1/plan/announcement",
    KEYS.plan_command: "htmpc/@v1/mm1/plan/command",
    KEYS.plan_event: "htmpc/@v1/mm1/plan/event",
    KEYS.ctrl_status: "htmpc/@v1/mm1/ctrl/status",
    KEYS.plant_step_request: "htmpc/@v1/mm1/plant/step/request",
    KEYS.plant_step_ack: "htmpc/@v1/mm1/plant/step/ack",
    KEYS.status("htmpc"): "htmpc/@v1/mm1/status/htmpc",
}
DATA_KEYS = list(LAYOUT)


def test_layout_is_exact_and_unique() -> None:
    assert {key: key for key in LAYOUT} == LAYOUT
    assert len(set(LAYOUT.values())) == len(LAYOUT)
    assert KEYS.root == f"{PREFIX}/mm1"
    assert KEYS.alive("htmpc") == "htmpc/@v1/mm1/@alive/htmpc"


@pytest.mark.parametrize("key", [*DATA_KEYS, KEYS.alive("htmpc")])
def test_keys_are_canonical_zenoh_key_expressions(key: str) -> None:
    assert str(zenoh.KeyExpr(key)) == key


def test_everything_matches_all_data_but_no_liveliness_token() -> None:
    everything = zenoh.KeyExpr(KEYS.everything)
    assert all(everything.includes(zenoh.KeyExpr(key)) for key in DATA_KEYS)
    assert not everything.intersects(zenoh.KeyExpr(KEYS.alive("htmpc")))
    assert not everything.intersects(zenoh.KeyExpr(Keys("mm2").cmd_base_twist))
    # The version chunk is verbatim: a bare wildcard cannot reach into a versioned layout.
    assert not zenoh.KeyExpr("htmpc/**").intersects(zenoh.KeyExpr(KEYS.cmd_base_twist))


@pytest.mark.parametrize(
    ("wildcard", "key", "name"),
    [
        (KEYS.all_alive, KEYS.alive("drivers-ur10"), "drivers-ur10"),
        (KEYS.all_status, KEYS.status("planner"), "planner"),
        (KEYS.all_bodies, KEYS.mocap_body("cup_2"), "cup_2"),
        (KEYS.all_state_epochs, KEYS.state_epoch("simplant"), "simplant"),
    ],
)
def test_wildcards_and_name_in(wildcard: str, key: str, name: str) -> None:
    assert zenoh.KeyExpr(wildcard).includes(zenoh.KeyExpr(key))
    assert KEYS.name_in(key, wildcard) == name


@pytest.mark.parametrize(
    ("wildcard", "key"),
    [
        (KEYS.all_alive, KEYS.status("a")),  # another family
        (KEYS.all_alive, Keys("mm2").alive("a")),  # another robot
        (KEYS.all_bodies, KEYS.all_bodies.replace("*", "a/b")),  # more than one chunk
        (KEYS.all_bodies, KEYS.all_bodies.replace("*", "")),  # empty chunk
        (KEYS.everything, KEYS.cmd_base_twist),  # not a single-star wildcard
    ],
)
def test_name_in_rejects_keys_outside_the_wildcard(wildcard: str, key: str) -> None:
    with pytest.raises(ValueError):
        KEYS.name_in(key, wildcard)


@pytest.mark.parametrize("bad", ["", "MM1", "1mm", "mm/1", "mm*", "@mm", "mm 1", "m" * 65, "mm$", None, 7])
def test_invalid_names_are_rejected_with_the_rule(bad: object) -> None:
    for build in (Keys, KEYS.status, KEYS.alive, KEYS.mocap_body):
        with pytest.raises(ValueError) as error:
            build(bad)  # type: ignore[arg-type]
        assert NAME_RULE in str(error.value)


def test_valid_names() -> None:
    assert Keys("m" * 64).robot == "m" * 64
    assert KEYS.status("drivers_ur10-sim") == "htmpc/@v1/mm1/status/drivers_ur10-sim"


def test_no_key_is_written_by_hand_elsewhere() -> None:
    """Every key comes from htmpc_stack.keys: no other module may spell the versioned prefix."""
    repo = Path(__file__).resolve().parents[1]
    allowed = {repo / "htmpc_stack" / "keys.py", Path(__file__).resolve()}
    tops = [top for top in repo.iterdir() if not top.name.startswith(".")]  # skips .venv, .git
    sources = [top for top in tops if top.suffix == ".py"] + [
        p for top in tops if top.is_dir() for p in top.rglob("*.py")
    ]
    offenders = [
        str(path.relative_to(repo))
        for path in sources
        if path not in allowed and "htmpc/@" in path.read_text(errors="replace")
    ]
    assert offenders == [], f"hand-written keys (use htmpc_stack.keys.Keys): {offenders}"
