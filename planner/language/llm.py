"""The language-model backend: an OpenAI-compatible chat-completions server (llama.cpp ``llama-server``,
Ollama, vLLM, ...) asked for the plan under :data:`~planner.language.plan.PLAN_SCHEMA`.

One request: a system prompt with the scene's entity names (by kind) and the rules of the plan, the
instruction as the user message, and ``response_format = {"type": "json_schema", ...}`` (structured
output: servers that support it constrain the answer to the schema). The answer is checked by
:func:`~planner.language.plan.validate_plan`; if it is not a valid plan, the model is asked once more with
its answer and the validation error; if that answer is not valid either, a :class:`LanguageModelError`
says so and nothing is planned. A server that is down, answers an HTTP error or takes longer than
``timeout_s`` is a :class:`LanguageModelError` at once (the client does not retry on its own).

Settings: :class:`LLMSettings` (base URL, model, timeout, API key); the environment variables
``HTMPC_LLM_URL``, ``HTMPC_LLM_MODEL`` and ``HTMPC_LLM_TIMEOUT_S`` give the defaults.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

from planner.language.errors import InstructionError, LanguageModelError
from planner.language.lexicon import BODY_HEIGHTS_M
from planner.language.plan import PLAN_SCHEMA, InstructionPlan, validate_plan
from planner.language.scene import ENTITY_KINDS, Scene
from stackbase.errors import ConfigError

DEFAULT_URL = "http://127.0.0.1:8080/v1"
"""llama.cpp's ``llama-server`` default, on this machine."""
DEFAULT_MODEL = "local"
DEFAULT_TIMEOUT_S = 30.0
SCHEMA_NAME = "instruction_plan"


def _env_float(name: str, default: float) -> float:
    text = os.environ.get(name)
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"{name}={text!r}: expected a number of seconds") from None


@dataclass(frozen=True)
class LLMSettings:
    """Where the model is and how long to wait for it.

    Attributes:
        base_url: the server's OpenAI-compatible API root (``.../v1``).
        model: model name sent with each request (llama.cpp ignores it; Ollama and vLLM need it).
        timeout_s: longest wait for one answer [s].
        api_key: sent as a bearer token; local servers accept any.
        temperature: sampling temperature (0: the most likely answer).
    """

    base_url: str = field(default_factory=lambda: os.environ.get("HTMPC_LLM_URL", DEFAULT_URL))
    model: str = field(default_factory=lambda: os.environ.get("HTMPC_LLM_MODEL", DEFAULT_MODEL))
    timeout_s: float = field(default_factory=lambda: _env_float("HTMPC_LLM_TIMEOUT_S", DEFAULT_TIMEOUT_S))
    api_key: str = "not-needed"
    temperature: float = 0.0

    def __post_init__(self) -> None:
        if not (self.base_url.startswith("http://") or self.base_url.startswith("https://")):
            raise ConfigError(f"LLM base URL {self.base_url!r}: expected http://host:port/v1")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise ConfigError(f"LLM timeout {self.timeout_s!r}: expected a number of seconds > 0")


def system_prompt(scene: Scene) -> str:
    """What the model is told: its job, the scene's names by kind, and the rules of the plan."""
    lines = ["You turn a robot operator's instruction into a plan for a mobile manipulator.",
             "Answer with one JSON object that follows the given JSON schema, and nothing else.",
             f"The scene {scene.name!r} has these entities (use these names exactly):"]
    for kind in ENTITY_KINDS:
        entities = scene.of_kind(kind)
        if entities:
            described = [e.name + (f" (also: {', '.join(e.aliases)})" if e.aliases else "")
                         + (f" (own body heights: {', '.join(f'{p} {h:g} m' for p, h in e.body_heights)})"
                            if e.body_heights else "") for e in entities]
            lines.append(f"- {kind}: {'; '.join(described)}")
    lines += [
        "Rules:",
        "- deliver_to needs a person; pick_up_from a place or object; go_to and hold_at_height any entity.",
        "- Heights are metres above the floor (90 cm is 0.9); null means the entity's usual height.",
        "- Heights by body part are a standing adult's: " + ", ".join(
            f"{part} {height:g} m" for part, height in BODY_HEIGHTS_M.items()) + ".",
        "- hold_at_height has exactly one of until_event (an event name) and duration_s (seconds).",
        "- Event names are lowercase words: \"until the ball is taken\" is \"ball taken\".",
        "- rounds is how many times the whole step list runs (\"twice\" is 2); 1 if not said.",
        "- A list like \"Red, Blue, then Yellow\" is one step per name, in that order.",
        "- Use only the names above; never invent one.",
    ]
    return "\n".join(lines)


class LLMBackend:
    """Plans by asking an OpenAI-compatible server (see the module docstring)."""

    name = "llm"

    def __init__(self, settings: LLMSettings | None = None) -> None:
        self.settings = settings or LLMSettings()
        import openai  # noqa: PLC0415  (only when the backend is used)

        self._openai = openai
        self._client = openai.OpenAI(base_url=self.settings.base_url, api_key=self.settings.api_key,
                                     timeout=self.settings.timeout_s, max_retries=0)

    def plan(self, text: str, scene: Scene) -> InstructionPlan:
        if not text.strip():
            raise InstructionError("the instruction is empty: say what to do, e.g. \"deliver to Red, then Blue\"")
        messages: list[dict[str, str]] = [{"role": "system", "content": system_prompt(scene)},
                                          {"role": "user", "content": text}]
        answer = self._ask(messages)
        try:
            return validate_plan(answer, scene)
        except InstructionError as first:
            messages += [{"role": "assistant", "content": answer},
                         {"role": "user", "content": f"That plan is not valid: {first}. Answer again with a "
                                                     f"corrected JSON plan for the same instruction."}]
            retry = self._ask(messages)
            try:
                return validate_plan(retry, scene)
            except InstructionError as second:
                raise LanguageModelError(f"the language model at {self.settings.base_url} gave no valid plan for "
                                         f"{text!r} after one retry: {second} (first answer: {first}); nothing "
                                         f"planned") from second

    def _ask(self, messages: list[dict[str, str]]) -> str:
        """One chat completion under the plan schema; the answer's text (or a tool call's arguments)."""
        url, oa = self.settings.base_url, self._openai
        try:
            create: Any = self._client.chat.completions.create  # the typed overloads know only OpenAI's models
            response = create(model=self.settings.model, messages=messages, temperature=self.settings.temperature,
                              response_format={"type": "json_schema", "json_schema": {
                                  "name": SCHEMA_NAME, "schema": PLAN_SCHEMA, "strict": True}})
        except oa.APITimeoutError as exc:
            raise LanguageModelError(f"the language model at {url} did not answer within "
                                     f"{self.settings.timeout_s:g} s (timeout); nothing planned") from exc
        except oa.APIConnectionError as exc:
            raise LanguageModelError(f"cannot reach the language model at {url}: {exc} (is the server running?); "
                                     f"nothing planned") from exc
        except oa.APIStatusError as exc:
            raise LanguageModelError(f"the language model at {url} answered HTTP {exc.status_code}: "
                                     f"{_short(exc.message)}; nothing planned") from exc
        except oa.OpenAIError as exc:
            raise LanguageModelError(f"the language model at {url} failed: {exc}; nothing planned") from exc
        return _content(response)


def _content(response: Any) -> str:
    """The JSON text of an answer: the message content, or the arguments of its first tool call."""
    choices = getattr(response, "choices", None) or []
    if not choices:
        return ""
    message = choices[0].message
    if message.content:
        return str(message.content)
    calls = getattr(message, "tool_calls", None) or []
    if calls:
        return str(calls[0].function.arguments)
    return ""


def _short(text: object, limit: int = 200) -> str:
    text = str(text)
    return text if len(text) <= limit else text[:limit] + "..."


def schema_json() -> str:
    """:data:`PLAN_SCHEMA` as JSON text (for docs and servers that take a file)."""
    return json.dumps(PLAN_SCHEMA, indent=2)
