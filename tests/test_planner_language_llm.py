"""The language-model backend against a fake OpenAI-compatible server on 127.0.0.1 (started here): scripted
answers to /v1/chat/completions, a server that is down, one that is too slow."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest
from helpers import free_port

from planner.language import InstructionPlan, LanguageModelError, load_scene, plan_instruction
from planner.language.cli import say_dry_run
from planner.language.llm import SCHEMA_NAME, LLMBackend, LLMSettings, system_prompt
from planner.language.plan import PLAN_SCHEMA, DeliverTo, HoldAtHeight

VALID = {"rounds": 1, "steps": [
    {"action": "deliver_to", "person": "Red", "height_m": None, "item": None},
    {"action": "hold_at_height", "target": "blue", "height_m": 1.2, "until_event": "ball taken", "duration_s": None}]}
UNKNOWN_PERSON = {"rounds": 1, "steps": [{"action": "deliver_to", "person": "Purple", "height_m": None, "item": None}]}


class FakeServer:
    """A chat-completions endpoint answering from a script: each entry is a plan (dict), raw text (str), or
    ("tool", plan) for an answer given as a tool call; ``delay_s`` before each answer."""

    def __init__(self, script: list[Any], delay_s: float = 0.0) -> None:
        self.script = list(script)
        self.delay_s = delay_s
        self.requests: list[dict[str, Any]] = []
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:  # noqa: N802  (http.server's name)
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                fake.requests.append({"path": self.path, "body": body})
                time.sleep(fake.delay_s)
                entry = fake.script.pop(0) if fake.script else "no more answers"
                message: dict[str, Any] = {"role": "assistant", "content": None}
                if isinstance(entry, tuple):
                    message["tool_calls"] = [{"id": "call_1", "type": "function",
                                              "function": {"name": "plan", "arguments": json.dumps(entry[1])}}]
                else:
                    message["content"] = entry if isinstance(entry, str) else json.dumps(entry)
                answer = json.dumps({"id": "fake", "object": "chat.completion", "created": 0, "model": "fake",
                                     "choices": [{"index": 0, "message": message, "finish_reason": "stop"}]}).encode()
                try:
                    self.send_response(200)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(answer)))
                    self.end_headers()
                    self.wfile.write(answer)
                except OSError:
                    pass  # the client gave up (timeout)

            def log_message(self, *args: Any) -> None:
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    def __enter__(self) -> FakeServer:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture(scope="module")
def scene():
    return load_scene()


def _backend(url: str, timeout_s: float = 5.0) -> LLMBackend:
    return LLMBackend(LLMSettings(base_url=url, model="fake", timeout_s=timeout_s))


@pytest.fixture
def serve() -> Iterator[Any]:
    servers: list[FakeServer] = []

    def start(script: list[Any], delay_s: float = 0.0) -> FakeServer:
        server = FakeServer(script, delay_s).__enter__()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.__exit__()


def test_a_valid_answer_is_the_plan(serve, scene):
    server = serve([VALID])
    planned = plan_instruction("give Red the cup, then hold it up for Blue", scene, backend=_backend(server.url))
    assert planned.plan == InstructionPlan((DeliverTo("Red"), HoldAtHeight("Blue", 1.2, "ball taken")))
    assert planned.mission.tasks[3].completion.event == "ball taken"
    (request,) = server.requests
    body = request["body"]
    assert request["path"] == "/v1/chat/completions" and body["model"] == "fake"
    assert body["response_format"] == {"type": "json_schema",
                                       "json_schema": {"name": SCHEMA_NAME, "schema": PLAN_SCHEMA, "strict": True}}
    system, user = body["messages"]
    assert system["role"] == "system" and "Red" in system["content"] and "chair 3" in system["content"]
    assert user == {"role": "user", "content": "give Red the cup, then hold it up for Blue"}


def test_an_invalid_answer_is_repaired_by_the_retry(serve, scene):
    server = serve([UNKNOWN_PERSON, VALID])
    plan = _backend(server.url).plan("deliver to Red, then hold for Blue", scene)
    assert plan.steps[0] == DeliverTo("Red")
    retry = server.requests[1]["body"]["messages"]
    assert [m["role"] for m in retry] == ["system", "user", "assistant", "user"]
    assert "Purple" in retry[2]["content"]
    assert "steps[0].person" in retry[3]["content"] and "not in the scene" in retry[3]["content"]


def test_an_answer_as_a_tool_call_is_taken(serve, scene):
    server = serve([("tool", VALID)])
    assert _backend(server.url).plan("deliver to Red", scene).steps[0] == DeliverTo("Red")


def test_still_invalid_after_the_retry_is_a_clear_error(serve, scene):
    server = serve(["Sure! Here is your plan: deliver to Red.", UNKNOWN_PERSON])
    with pytest.raises(LanguageModelError) as caught:
        plan_instruction("deliver to Red", scene, backend=_backend(server.url))
    message = str(caught.value)
    assert "no valid plan" in message and "after one retry" in message and "purple" in message.lower()
    assert "nothing planned" in message and len(server.requests) == 2


def test_a_server_that_is_down_is_a_clear_error_at_once(scene):
    url = f"http://127.0.0.1:{free_port()}/v1"
    start = time.monotonic()
    with pytest.raises(LanguageModelError, match="cannot reach the language model at .*is the server running"):
        _backend(url).plan("deliver to Red", scene)
    assert time.monotonic() - start < 3.0


def test_a_slow_server_times_out(serve, scene):
    server = serve([VALID], delay_s=2.0)
    start = time.monotonic()
    with pytest.raises(LanguageModelError, match=r"did not answer within 0.3 s \(timeout\)"):
        _backend(server.url, timeout_s=0.3).plan("deliver to Red", scene)
    assert time.monotonic() - start < 1.5


def test_say_dry_run_with_the_llm_backend(serve, capsys):
    from planner.language.scene import DEFAULT_SCENE

    server = serve([VALID])
    assert say_dry_run("deliver to Red, then hold for Blue", DEFAULT_SCENE, "llm", "ht", llm_url=server.url) == 0
    assert "2. hold at Blue at 1.2 m until event 'ball taken'" in capsys.readouterr().out
    down = f"http://127.0.0.1:{free_port()}/v1"
    assert say_dry_run("deliver to Red", DEFAULT_SCENE, "llm", "ht", llm_url=down) == 1
    assert "cannot reach the language model" in capsys.readouterr().err


def test_system_prompt_lists_the_names_by_kind(scene):
    prompt = system_prompt(scene)
    assert "- person: Red (also: red person, person 1, person_1); Blue" in prompt
    assert "- place: table" in prompt and "ball taken" in prompt
    assert "head 1.57 m" in prompt and "waist 1.05 m" in prompt  # the embedded reader's figures, for "checked"


def test_settings_are_checked():
    from stackbase.errors import ConfigError

    with pytest.raises(ConfigError, match="base URL"):
        LLMSettings(base_url="127.0.0.1:8080")
    with pytest.raises(ConfigError, match="timeout"):
        LLMSettings(timeout_s=0)


# --------------------------------------------------------------------------------------------------
# both backends configured ("checked"): the embedded reader's plan and the model's, compared
RED_BLUE = {"rounds": 1, "steps": [
    {"action": "deliver_to", "person": "Red", "height_m": None, "item": "the cup"},
    {"action": "deliver_to", "person": "Blue", "height_m": None, "item": None}]}
BLUE_RED = {"rounds": 1, "steps": [RED_BLUE["steps"][1], RED_BLUE["steps"][0]]}


def _checked(url: str):
    from planner.language.checked import CheckedBackend
    from planner.language.grammar import GrammarBackend

    return CheckedBackend(GrammarBackend(), _backend(url))


def test_checked_plans_when_both_agree_on_what_moves_the_robot(serve, scene):
    server = serve([RED_BLUE])
    planned = plan_instruction("bring the cup to Red, then to Blue", scene, backend=_checked(server.url))
    assert planned.plan == InstructionPlan((DeliverTo("Red", None, "cup"), DeliverTo("Blue", None, "cup")))
    assert len(server.requests) == 1  # the items differ ("the cup", None): not compared, the reader's kept


def test_checked_refuses_a_disagreement_and_shows_both_plans(serve, scene):
    from planner.language import InstructionError

    server = serve([BLUE_RED])
    with pytest.raises(InstructionError) as caught:
        plan_instruction("deliver to Red, then Blue", scene, backend=_checked(server.url))
    message = str(caught.value)
    assert caught.value.reason == "disagreement" and "disagree; nothing planned" in message
    reader, model = message.split("language model:")
    assert "1. deliver to Red" in reader and "2. deliver to Blue" in reader
    assert "1. deliver to Blue" in model and "2. deliver the cup to Red" in model


def test_checked_keeps_the_readers_refusal_and_shows_the_models_plan(serve, scene):
    from planner.language import InstructionError

    server = serve([RED_BLUE])
    with pytest.raises(InstructionError) as caught:
        plan_instruction("deliver to Red and Blue, but not Yellow", scene, backend=_checked(server.url))
    assert caught.value.reason == "negation"
    assert "negation" in str(caught.value) and "the language model's plan was" in str(caught.value)


def test_checked_with_the_model_down_plans_nothing(scene):
    with pytest.raises(LanguageModelError, match="cannot reach the language model"):
        plan_instruction("deliver to Red", scene, backend=_checked(f"http://127.0.0.1:{free_port()}/v1"))


def test_checked_by_name_and_through_say_dry_run(serve, scene, capsys, monkeypatch):
    from planner.language.scene import DEFAULT_SCENE

    server = serve([RED_BLUE, BLUE_RED])
    monkeypatch.setenv("HTMPC_LLM_URL", server.url)
    assert plan_instruction("deliver to Red, then Blue", scene, backend="checked").plan.steps[0] == DeliverTo("Red")
    assert say_dry_run("deliver to Red, then Blue", DEFAULT_SCENE, "checked", "ht", llm_url=server.url) == 1
    err = capsys.readouterr().err
    assert "disagree" in err and "embedded reader:" in err and "language model:" in err
