"""The openai designer against a real chat-completions server on 127.0.0.1 (started here).

The server speaks the protocol over HTTP (respx does not intercept the SDK's client); each request
takes the next scripted behaviour: a good reply, a reply without code, a truncated one, a 429, a 500,
a body that is not JSON, or a stall longer than the client timeout.
"""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from lere.config import EvolutionConfig
from lere.evolution.designers import (Budget, BudgetExceeded, DesignerError, DesignRequest, OpenAIDesigner,
                                      estimate_tokens)
from lere.evolution.extract import extract_reward_code

GOOD_CODE = '''import numpy as np

WEIGHTS = {"global": {"S_dl": 1.0}, "local": {"P_F": -0.5}}


def global_terms(ctx):
    return {"S_dl": ctx.c.se_mean}


def local_terms(ctx):
    return {"P_F": ctx.c.per_penalty}
'''
GOOD_REPLY = f"Plan: reward SE, penalise PER.\n```python\n{GOOD_CODE}```\n"


class ChatServer:
    """A scripted OpenAI-compatible /v1/chat/completions endpoint."""

    def __init__(self, script):
        self.script = list(script)
        self.requests: list[dict] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                length = int(self.headers.get("content-length", 0))
                body = json.loads(self.rfile.read(length))
                server.requests.append(body)
                action = server.script.pop(0) if server.script else "good"
                if action == "old_server":  # knows only max_tokens, like older local servers
                    if "max_completion_tokens" in body:
                        return self._send(400, {"error": {"message": "Unrecognized request argument supplied: "
                                                                     "max_completion_tokens"}})
                    action = "good"
                if action == "stall":
                    time.sleep(1.5)
                    return self._send(200, server.completion(body, GOOD_REPLY))
                if action in ("400", "429", "500"):
                    headers = {"retry-after": "0"} if action == "429" else {}
                    return self._send(int(action), {"error": {"message": f"scripted {action}"}}, headers)
                if action == "badjson":
                    return self._raw(200, b"{not json")
                text = {"good": GOOD_REPLY, "nocode": "I would reward SE.",
                        "truncated": "Plan...\n```python\nWEIGHTS = {\"global\": {"}[action]
                finish = "length" if action == "truncated" else "stop"
                return self._send(200, server.completion(body, text, finish))

            def _send(self, status, payload, headers=None):
                self._raw(status, json.dumps(payload).encode(), headers)

            def _raw(self, status, data, headers=None):
                try:
                    self.send_response(status)
                    self.send_header("content-type", "application/json")
                    self.send_header("content-length", str(len(data)))
                    for k, v in (headers or {}).items():
                        self.send_header(k, v)
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up on a stall
                    pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    @staticmethod
    def completion(body, text, finish="stop"):
        return {"id": "chatcmpl-1", "object": "chat.completion", "created": 0, "model": body["model"],
                "choices": [{"index": 0, "message": {"role": "assistant", "content": text},
                             "finish_reason": finish}],
                "usage": {"prompt_tokens": 100, "completion_tokens": len(text) // 4,
                          "total_tokens": 100 + len(text) // 4}}

    @property
    def url(self):
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()


def request(i=0):
    return DesignRequest(method="lere", round_index=0, candidate_index=i, n_candidates=3,
                         messages=({"role": "system", "content": "You design rewards."},
                                   {"role": "user", "content": "Write one."}))


def designer(server, tmp_path, **overrides):
    cfg = EvolutionConfig(designer="openai", base_url=server.url, model="local-model", request_timeout=0.5,
                          max_retries=overrides.pop("max_retries", 3), retry_backoff=0.01, **overrides)
    budget = Budget.for_config(cfg, tmp_path / "budget.json")
    return OpenAIDesigner(cfg, budget, tmp_path / "llm", api_key="test-key"), budget


def test_good_reply_is_logged_and_charged(tmp_path):
    with ChatServer(["good"]) as server:
        d, budget = designer(server, tmp_path)
        reply = d.propose(request())
    assert extract_reward_code(reply.text, reply.finish_reason).code == GOOD_CODE
    assert (reply.prompt_tokens, reply.attempts, reply.model) == (100, 1, "local-model")
    sent = server.requests[0]
    assert sent["temperature"] == 1.0 and sent["model"] == "local-model" and "n" not in sent
    assert sent["messages"][1]["content"] == "Write one."
    logs = sorted((tmp_path / "llm").glob("*.json"))
    assert len(logs) == 1
    log = json.loads(logs[0].read_text())
    assert log["request"]["messages"] == sent["messages"]
    assert log["response"]["choices"][0]["message"]["content"] == reply.text
    assert log["usage"]["prompt_tokens"] == 100
    assert (budget.queries, budget.prompt_tokens) == (1, 100)
    # the budget survives a restart
    again = Budget.for_config(d._config, tmp_path / "budget.json")
    assert (again.queries, again.tokens) == (budget.queries, budget.tokens)


def test_retries_429_500_stall_and_bad_json_then_succeeds(tmp_path):
    with ChatServer(["429", "500", "stall", "badjson", "good"]) as server:
        d, budget = designer(server, tmp_path, max_retries=4)
        reply = d.propose(request())
    assert reply.attempts == 5 and extract_reward_code(reply.text).ok
    assert budget.queries == 5
    logs = [json.loads(p.read_text()) for p in sorted((tmp_path / "llm").glob("*.json"))]
    assert [("error" in entry) for entry in logs] == [True, True, True, True, False]
    assert "429" in logs[0]["error"] and "500" in logs[1]["error"] and "Timeout" in logs[2]["error"]


def test_retries_are_bounded_with_a_typed_error(tmp_path):
    with ChatServer(["500"] * 10) as server:
        d, budget = designer(server, tmp_path, max_retries=2)
        with pytest.raises(DesignerError, match="3 attempt"):
            d.propose(request())
    assert len(server.requests) == 3 and budget.queries == 3


def test_client_errors_are_not_retried(tmp_path):
    with ChatServer(["400", "good"]) as server:
        d, _ = designer(server, tmp_path)
        with pytest.raises(DesignerError, match="1 attempt"):
            d.propose(request())
    assert len(server.requests) == 1


def test_malformed_and_truncated_replies_are_executability_failures(tmp_path):
    with ChatServer(["nocode", "truncated"]) as server:
        d, _ = designer(server, tmp_path)
        nocode, truncated = d.propose(request(0)), d.propose(request(1))
    assert extract_reward_code(nocode.text, nocode.finish_reason).stage == "no_code"
    assert truncated.finish_reason == "length"
    assert extract_reward_code(truncated.text, truncated.finish_reason).stage == "truncated"


def test_budget_is_enforced_before_sending(tmp_path):
    with ChatServer(["good", "good"]) as server:
        d, budget = designer(server, tmp_path, max_queries=1)
        d.propose(request())
        with pytest.raises(BudgetExceeded, match="max_queries=1"):
            d.propose(request(1))
        assert len(server.requests) == 1
    with ChatServer(["good"]) as server:
        msgs = request().messages
        limit = 16_384 + estimate_tokens(msgs) - 1  # one token short of prompt estimate + reply reserve
        d, _ = designer(server, tmp_path / "b", max_tokens_total=limit)
        with pytest.raises(BudgetExceeded, match="max_tokens_total"):
            d.propose(request())
        assert server.requests == []


def test_missing_key_without_local_endpoint_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    cfg = EvolutionConfig(designer="openai")
    with pytest.raises(ValueError, match="OPENAI_API_KEY"):
        OpenAIDesigner(cfg, Budget.for_config(cfg))


def test_server_without_max_completion_tokens_gets_max_tokens(tmp_path):
    with ChatServer(["old_server", "old_server", "old_server"]) as server:
        d, budget = designer(server, tmp_path, max_retries=0)  # the switch is not a retry of a failure
        assert d.propose(request()).attempts == 2
        assert d.propose(request(1)).attempts == 1
    sent = server.requests
    assert "max_completion_tokens" in sent[0] and sent[1]["max_tokens"] == 16_384 and "max_completion_tokens" not in sent[2]
    assert budget.queries == 3
