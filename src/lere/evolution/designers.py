"""Who writes reward code: an OpenAI-compatible chat model, or the deterministic offline designer.

A designer turns one :class:`DesignRequest` (the chat messages *and* the structured feedback they
were rendered from) into one :class:`DesignReply` (the interface, :mod:`lere.evolution.design`); the loop sends one request per candidate (the
``n`` parameter is not relied on: local servers ignore it). ``DESIGNERS`` maps a name to a factory.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lere.config import EvolutionConfig
from lere.evolution.design import (BudgetExceeded, Designer, DesignerError, DesignerUnreachable, DesignReply,
                                   DesignRequest)
from lere.evolution.offline import OfflineDesigner
from lere.io import atomic_write_json

__all__ = ["DesignRequest", "DesignReply", "Designer", "DesignerError", "BudgetExceeded", "DesignerUnreachable",
           "Budget",
           "OpenAIDesigner", "openai_api_key", "DESIGNERS", "make_designer", "estimate_tokens"]


def estimate_tokens(messages: Sequence[Mapping[str, str]]) -> int:
    """Upper-side estimate of the prompt tokens (3 characters per token, plus per-message framing).

    English prose and code tokenise at about 4 characters per token; 3 keeps the pre-send check safe.
    """
    return sum(math.ceil(len(m.get("content", "")) / 3) + 4 for m in messages)


@dataclass
class Budget:
    """Queries and tokens spent by a run, persisted so that a resumed run keeps counting."""

    max_queries: int
    max_tokens: int
    reserve_per_request: int
    """completion tokens reserved before sending (the per-request cap)"""
    path: Path | None = None
    queries: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    log: list[dict[str, Any]] = field(default_factory=list)

    @property
    def tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens

    def check(self, prompt_estimate: int) -> None:
        """Raise :class:`BudgetExceeded` unless one more request of this size fits."""
        if self.queries + 1 > self.max_queries:
            raise BudgetExceeded(f"query budget exhausted: {self.queries} of max_queries={self.max_queries} used",
                                 0)
        need = self.tokens + prompt_estimate + self.reserve_per_request
        if need > self.max_tokens:
            raise BudgetExceeded(f"token budget: {self.tokens} used + ~{prompt_estimate} prompt + "
                                 f"{self.reserve_per_request} reply > max_tokens_total={self.max_tokens}", 0)

    def charge(self, prompt_tokens: int, completion_tokens: int) -> None:
        self.prompt_tokens += prompt_tokens
        self.completion_tokens += completion_tokens
        self.save()

    def count_query(self) -> None:
        self.queries += 1
        self.save()

    def refund_query(self) -> None:
        """Un-count a request that never reached a server (counted before sending, so that a kill
        mid-request cannot leave it uncounted)."""
        self.queries -= 1
        self.save()

    def save(self) -> None:
        if self.path is not None:
            atomic_write_json(self.path, {"queries": self.queries, "prompt_tokens": self.prompt_tokens,
                                          "completion_tokens": self.completion_tokens})

    @classmethod
    def for_config(cls, config: EvolutionConfig, path: Path | None = None) -> Budget:
        budget = cls(config.max_queries, config.max_tokens_total, config.max_reply_tokens, path)
        if path is not None and path.is_file():
            data = json.loads(path.read_text(encoding="utf-8"))
            budget.queries = int(data["queries"])
            budget.prompt_tokens = int(data["prompt_tokens"])
            budget.completion_tokens = int(data["completion_tokens"])
        return budget


_RETRY_STATUS = frozenset({408, 409, 429})


def openai_api_key(config: EvolutionConfig, api_key: str | None = None) -> str:
    """The key the openai designer sends (``api_key``, else OPENAI_API_KEY; '' for a keyless local server);
    callers that start long work first check it here, before anything runs."""
    key = api_key if api_key is not None else os.environ.get("OPENAI_API_KEY", "")
    if not key and not config.base_url:
        raise ValueError("designer 'openai' needs OPENAI_API_KEY in the environment (or base_url set to a "
                         "local OpenAI-compatible server)")
    return key


class OpenAIDesigner:
    """Chat completions through the official ``openai`` SDK, against any OpenAI-compatible endpoint.

    Retries (bounded by ``max_retries``) on timeouts, connection errors, 408/409/429 and 5xx, with
    exponential backoff from ``retry_backoff`` (a ``Retry-After`` header wins, capped at 60 s); other
    errors fail at once. The reply cap is sent as ``max_completion_tokens``; a server that rejects that
    name gets ``max_tokens`` from then on. The budget is checked before every request. Every request,
    reply, error and usage record goes to ``log_dir`` as one JSON file per attempt.
    """

    is_llm = True

    def __init__(self, config: EvolutionConfig, budget: Budget, log_dir: Path | None = None,
                 api_key: str | None = None, sleep: Callable[[float], None] = time.sleep) -> None:
        import openai

        key = openai_api_key(config, api_key)
        self.name = "openai"
        self._openai = openai
        self._config = config
        self._budget = budget
        self._log_dir = log_dir
        self._sleep = sleep
        # The SDK's own retries are off: ours are counted against the budget and logged.
        self._client = openai.OpenAI(api_key=key or "not-needed", base_url=config.base_url or None,
                                     timeout=config.request_timeout, max_retries=0)
        # OpenAI's current name for the reply cap; servers that only know the older ``max_tokens``
        # reject it with a 400 naming the parameter, and from then on get ``max_tokens``
        self._cap_param = "max_completion_tokens"

    def _log(self, record: dict[str, Any]) -> None:
        if self._log_dir is None:
            return
        self._log_dir.mkdir(parents=True, exist_ok=True)
        index = len(list(self._log_dir.glob("request_*.json")))
        atomic_write_json(self._log_dir / f"request_{index:05d}.json", record)

    def _retry_delay(self, attempt: int, exc: Exception) -> float:
        delay = self._config.retry_backoff * (2.0 ** attempt)
        response = getattr(exc, "response", None)
        header = response.headers.get("retry-after") if response is not None else None
        if header is not None:
            try:
                delay = min(60.0, max(0.0, float(header)))
            except ValueError:
                pass
        return delay

    def propose(self, request: DesignRequest) -> DesignReply:
        cfg = self._config
        messages = [dict(m) for m in request.messages]
        estimate = estimate_tokens(messages)
        errors: list[str] = []
        attempt = retries = 0
        reached = False  # whether any attempt got an answer from a server (an error status counts)
        while True:
            attempt += 1
            body = {"model": cfg.model, "messages": messages, "temperature": cfg.temperature,
                    self._cap_param: cfg.max_reply_tokens}
            self._budget.check(estimate)
            self._budget.count_query()
            started = time.time()
            entry: dict[str, Any] = {"round": request.round_index, "candidate": request.candidate_index,
                                     "attempt": attempt, "request": body, "started": started}
            try:
                response = self._client.chat.completions.create(**body)
                data = response.model_dump(mode="json")
                choice = response.choices[0]
                text = choice.message.content
                if not isinstance(text, str):
                    raise ValueError("the reply has no message content")
            except Exception as exc:  # classified below; anything unexpected is not retried
                switch = self._rejects_cap_param(exc)
                retry = self._retryable(exc)
                unreached = self._unreached(exc)
                if unreached:
                    self._budget.refund_query()
                else:
                    reached = True
                entry.update(error=f"{type(exc).__name__}: {exc}", retry=retry or switch,
                             reached_server=not unreached, seconds=time.time() - started)
                self._log(entry)
                errors.append(f"{type(exc).__name__}: {str(exc)[:200]}")
                if switch:  # not a failure of the server: resend at once with the older parameter name
                    self._cap_param = "max_tokens"
                    continue
                if not retry:
                    raise DesignerError(f"request failed: {errors[-1]}", attempt) from exc
                if retries >= cfg.max_retries:
                    if not reached:
                        raise DesignerUnreachable(f"no server answered at {cfg.base_url or 'the OpenAI API'} "
                                                  f"({attempt} attempts): {errors[-1]}", attempt) from exc
                    raise DesignerError(f"no reply after {cfg.max_retries} retries; last error {errors[-1]}",
                                        attempt) from exc
                self._sleep(self._retry_delay(retries, exc))
                retries += 1
                continue
            usage = response.usage
            prompt_tokens = int(usage.prompt_tokens) if usage is not None else estimate
            completion_tokens = (int(usage.completion_tokens) if usage is not None
                                 else math.ceil(len(text) / 3))
            self._budget.charge(prompt_tokens, completion_tokens)
            entry.update(response=data, usage={"prompt_tokens": prompt_tokens,
                                               "completion_tokens": completion_tokens,
                                               "reported": usage is not None},
                         seconds=time.time() - started)
            self._log(entry)
            return DesignReply(text=text, finish_reason=choice.finish_reason, designer=self.name,
                               model=str(response.model or cfg.model), prompt_tokens=prompt_tokens,
                               completion_tokens=completion_tokens, attempts=attempt)

    def _rejects_cap_param(self, exc: Exception) -> bool:
        return (self._cap_param == "max_completion_tokens" and isinstance(exc, self._openai.BadRequestError)
                and "max_completion_tokens" in str(exc))

    def _unreached(self, exc: Exception) -> bool:
        """The request never reached a server: a connection error that is not a timeout (a timed-out
        request may have been received and billed)."""
        o = self._openai
        return isinstance(exc, o.APIConnectionError) and not isinstance(exc, o.APITimeoutError)

    def _retryable(self, exc: Exception) -> bool:
        o = self._openai
        if isinstance(exc, (o.APITimeoutError, o.APIConnectionError)):
            return True
        if isinstance(exc, o.APIStatusError):
            return exc.status_code in _RETRY_STATUS or exc.status_code >= 500
        # a body that is not a chat completion (bad JSON, no choices): a misbehaving proxy, worth a retry
        return isinstance(exc, (o.APIResponseValidationError, json.JSONDecodeError, ValueError, IndexError,
                                AttributeError, TypeError))


def _offline(config: EvolutionConfig, budget: Budget, log_dir: Path | None) -> Designer:
    return OfflineDesigner()


def _openai(config: EvolutionConfig, budget: Budget, log_dir: Path | None) -> Designer:
    return OpenAIDesigner(config, budget, log_dir)


DESIGNERS: dict[str, Callable[[EvolutionConfig, Budget, Path | None], Designer]] = {
    "offline": _offline,
    "openai": _openai,
}


def make_designer(config: EvolutionConfig, budget: Budget, log_dir: Path | None = None) -> Designer:
    """The designer named by ``config.designer``."""
    try:
        factory = DESIGNERS[config.designer]
    except KeyError:
        raise ValueError(f"designer {config.designer!r} is unknown; valid: {sorted(DESIGNERS)}") from None
    return factory(config, budget, log_dir)
