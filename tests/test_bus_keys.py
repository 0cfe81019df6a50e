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


# --- every key has a rule: who may put, who may subscribe, its payload cap (issue 21) ------------------------------
def _keys_of_the_layout() -> dict[str, str]:
    """Every key :class:`Keys` can build, by member name; a member the test does not know fails it, so that a key
    added to :class:`Keys` cannot miss its rule in KEY_RULES."""
    import inspect

    helpers = {"root", "own_alive", "run_alive", "node_of_run", "name_in", "robot"}
    wildcards = {"everything", "all_bodies", "all_plant_bodies", "all_status", "all_alive", "all_state_epochs"}
    built: dict[str, str] = {}
    for name, member in inspect.getmembers(Keys):
        if name.startswith("_") or name in helpers or name in wildcards:
            continue
        if isinstance(member, property):
            built[name] = getattr(KEYS, name)
        elif inspect.isfunction(member):
            params = [p for p in inspect.signature(member).parameters if p != "self"]
            if params[:1] == ["node"] or params[:1] == ["source"] or params[:1] == ["name"]:
                built[name] = member(KEYS, "x1")
                if name == "alive":
                    built["alive/run"] = member(KEYS, "x1", "r1")
            else:
                raise AssertionError(f"Keys.{name}: a new kind of member; give it a KeyRule and teach this test")
        else:
            raise AssertionError(f"Keys.{name}: a new kind of member; give it a KeyRule and teach this test")
    return built


def test_every_key_of_the_layout_has_exactly_one_rule() -> None:
    from htmpc_stack.keys import KEY_RULES, rule_for

    built = _keys_of_the_layout()
    assert len(built) >= 25  # the enumeration found the layout
    for name, key in built.items():
        relative = key.removeprefix(f"{KEYS.root}/")
        matching = [rule.pattern for rule in KEY_RULES if rule.matches(relative)]
        assert len(matching) == 1, f"Keys.{name} ({key}) matches the rules {matching}: it needs exactly one"
        assert rule_for(key) is not None
    # And no rule is left without a key: a family removed from Keys goes from the table too.
    used = {rule_for(key).pattern for key in built.values()}  # type: ignore[union-attr]
    assert used == {rule.pattern for rule in KEY_RULES}


def test_the_rules_say_who_may_put_on_the_keys_that_move_the_robot() -> None:
    from htmpc_stack.keys import CONTROLLER, DRIVER, MOCAP, OPERATOR, PLANNER, PLANT, RECORDER, rule_for

    def puts(key: str) -> tuple[str, ...]:
        return rule_for(key).put  # type: ignore[union-attr]

    assert puts(KEYS.cmd_arm_joint_velocity) == puts(KEYS.cmd_base_twist) == (CONTROLLER,)
    assert puts(KEYS.state_arm_joints) == puts(KEYS.state_base_odom) == (DRIVER,)
    assert puts(KEYS.state_base_pose) == puts(KEYS.mocap_body("a")) == (MOCAP,)
    assert set(puts(KEYS.state_epoch("a"))) == {PLANT, DRIVER, MOCAP}
    assert puts(KEYS.plan_tasks) == (PLANNER,)
    assert puts(KEYS.plan_command) == puts(KEYS.plan_instruction) == puts(KEYS.plan_event) == (OPERATOR,)
    from htmpc_stack.keys import KEY_RULES

    assert all(RECORDER in rule.subscribe for rule in KEY_RULES if not rule.liveliness)
    assert all(RECORDER not in rule.put for rule in KEY_RULES if rule.pattern not in ("status/*", "@alive/**"))


def test_docs_security_lists_every_rule_as_the_code_has_it() -> None:
    from htmpc_stack.keys import KEY_RULES

    text = (Path(__file__).resolve().parents[1] / "docs" / "SECURITY.md").read_text()
    for rule in KEY_RULES:
        row = next((line for line in text.splitlines() if line.startswith(f"| `{rule.pattern}`")), None)
        assert row is not None, f"docs/SECURITY.md has no row for {rule.pattern}"
        cells = [cell.strip() for cell in row.strip("|").split("|")]
        assert cells[1] == ", ".join(rule.put) and cells[2] == ", ".join(rule.subscribe), row
