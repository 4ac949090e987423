"""The whole LERE / EUREKA loop with the offline designer on a tiny scenario: run directory, accounting,
R_opt bookkeeping, ablation switches in the prompts, resume after a kill, and the openai designer
against a local chat-completions server.

Training uses a cheap stand-in trainer (below) so the loop tests run in seconds: it "learns" by
choosing, among the reference policies, the one with the highest cooperative return under the
candidate reward on a training episode, then evaluates it like the MADDPG trainer does. The real
MADDPG trainer is exercised by the slow test at the end (``lere evolve --preset smoke``).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lere.config import EvolutionConfig, LereConfig, MaddpgConfig, RadioParams, ScenarioConfig
from lere.evolution import OfflineDesigner, load_result, run_eureka, run_lere
from lere.evolution.bank import collect_bank
from lere.evolution.designers import DesignRequest
from lere.evolution.extract import extract_reward_code
from lere.evolution.offline import parse_weights
from lere.rewards.terms import TermStatistics

HERE = __name__
SELECTION_TRAINER = f"{HERE}:selection_trainer"
POLICY_CHOICES = ("hover", "random", "hover+noise")


def _episodes(policy, reward, sc, motion, seeds, realizations, keep_records=False):
    """Run ``policy`` on the test seeds: S_ep, PER_ep, per-episode reward statistics (torch-free, fast)."""
    from lere.env import UavCellFreeEnv
    from lere.rewards import EpisodeTermStats

    env = UavCellFreeEnv(sc, motion=motion, reward=reward, realizations=realizations, keep_records=keep_records)
    rows, records = [], []
    for s in seeds:
        obs = env.reset_arrays(seed=s)
        policy.reset(env)
        stats, done = EpisodeTermStats(env.n_agents), False
        while not done:
            obs, r, done, info = env.step_arrays(policy.act(obs, env))
            stats.add(r, info["reward_terms"], info["record"])
        rows.append({**env.episode_metrics(), "terms": stats.summary()})
        if keep_records:
            records.append(env.episode_record())
    return rows, records


def _evaluation(rows, episode):
    """A periodic-evaluation row as ``lere.marl.train`` writes it (metric summaries and reward terms)."""
    stats = TermStatistics.average([r["terms"] for r in rows])
    return {"episode": episode, "S_ep_mean": float(np.mean([r["S_ep"] for r in rows])),
            "PER_ep_mean": float(np.mean([r["PER_ep"] for r in rows])), "return_mean": stats.agent_return.mean,
            **{k: v for k, v in stats.to_row().items() if k != "return"}}


def selection_trainer(job):
    """Reward-driven choice among reference policies (not MADDPG), in the parts of ``lere.marl.job``'s schema the
    loop reads."""
    from lere.baselines import make_policy
    from lere.evolution.bank import NoisyPolicy
    from lere.rewards import load_reward

    def policy(name):
        if name.endswith("+noise"):
            return NoisyPolicy(make_policy(name[:-6], seed=job.seed), 0.5, seed=job.seed)
        return make_policy(name, seed=job.seed)

    reward = load_reward(job.reward_code, name=job.name)
    sc = job.config.scenario
    best, evaluations, history = None, [], []
    for k, name in enumerate(POLICY_CHOICES):
        rows, _ = _episodes(policy(name), reward, sc, job.motion, (job.seed + 77,), sc.radio.realizations)
        ret = rows[0]["terms"].cooperative_return
        history.append({"episode": k + 1, "S_ep": rows[0]["S_ep"], "PER_ep": rows[0]["PER_ep"], "return": ret})
        if best is None or ret > best[0]:
            best = (ret, name, rows)
        evaluations.append(_evaluation(best[2], k + 1))
    seeds = tuple(range(job.eval_seed, job.eval_seed + job.eval_episodes))
    rows, records = _episodes(policy(best[1]), reward, sc, job.motion, seeds, sc.radio.eval_realizations, True)
    paths = []
    for rec, seed in zip(records, seeds):
        paths.append(f"eval/seed_{seed}.npz")
        rec.save(Path(job.out) / paths[-1])
    return {"status": "ok", "S_ep": float(np.mean([r["S_ep"] for r in rows])),
            "PER_ep": float(np.mean([r["PER_ep"] for r in rows])), "chosen": best[1],
            "eval_records": paths, "evaluations": evaluations, "history": history, "policy_dir": "."}


def tiny_config(**evo) -> LereConfig:
    sc = ScenarioConfig(n_uavs=3, n_ues=5, episode_length=6, se_window=2,
                        radio=RadioParams(realizations=8, eval_realizations=8))
    base = dict(iterations=1, candidates=2, eureka_iterations=1, eureka_candidates=2, train_episodes=3,
                eval_episodes=2, rlac_episodes_per_policy=1, micro_samples=3, workers=2, job_timeout=300.0)
    return LereConfig(scenario=sc, maddpg=MaddpgConfig(eval_seed=500),
                      evolution=EvolutionConfig(**{**base, **evo}))


@pytest.fixture(scope="module")
def bank_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bank")
    collect_bank(tiny_config(), folder, seed=0)
    return folder


@pytest.fixture(scope="module")
def bank(bank_dir):
    return collect_bank(tiny_config(), bank_dir, seed=0)  # reloaded from disk, not collected again


@pytest.fixture(scope="module")
def lere_run(tmp_path_factory, bank):
    out = tmp_path_factory.mktemp("lere") / "run"
    return run_lere(tiny_config(), out, seed=0, progress=False, trainer=SELECTION_TRAINER, bank=bank)


def messages(out: Path, r: int, c: int = 0) -> list[dict]:
    return json.loads((out / "rounds" / f"r{r}" / f"c{c}" / "reply.json").read_text())["messages"]


def test_lere_run_directory_accounting_and_r_opt(lere_run):
    res, out = lere_run, lere_run.out
    assert res.status == "complete" and res.method == "lere" and not res.is_llm
    for r in range(2):
        for c in range(2):
            for name in ("reply.json", "reward.py", "screen.json", "job/result.json"):
                assert (out / "rounds" / f"r{r}" / f"c{c}" / name).is_file(), (r, c, name)
    a = res.accounting
    assert a["generated"] == a["candidates"] == 4 and a["executable"] == 4 and a["executability_rate"] == 1.0
    assert a["llm_queries"] == 0 and a["total_tokens"] == 0 and "not an LLM" in a["designer"]
    assert a["rlac_checked"] == 4 and a["rlac_pass_rate"] == a["rlac_passed"] / 4
    # R_opt is the best R_i* over the rounds, and its code and policy are where the result says
    bests = [b for b in res.per_round_best if b is not None]
    assert res.best_metrics["S_ep"] == max(b["S_ep"] for b in bests)
    assert (out / "R_opt.py").read_text() == res.best_code
    round_best = bests[res.best_metrics["round"]]
    assert round_best["name"] == res.best_name
    assert res.best_policy_dir.is_dir()
    history = json.loads((out / "history.json").read_text())
    assert [h["round_index"] for h in history] == [0, 1]
    again = load_result(out)
    assert again.best_code == res.best_code and again.per_round_best == res.per_round_best
    assert "R_opt" in (out / "report.md").read_text()
    rows = (out / "candidates.csv").read_text().splitlines()
    assert rows[0].startswith("round,name,executable") and len(rows) == 1 + 4
    assert (out / "evolution.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_prompts_carry_planner_history_and_all_feedback(lere_run):
    out = lere_run.out
    planner = messages(out, 0)[1]["content"]
    assert "Planner (initial round)" in planner and "step by step" in planner
    reflection = messages(out, 1)[1]["content"]
    assert "Reflective evolution (round 1)" in reflection and "R_opt (historical best)" in reflection
    for kind in ("Macro feedback", "Micro feedback", "Logic feedback"):
        assert kind in reflection
    # every message actually sent in the run has every placeholder filled
    for reply in out.rglob("reply.json"):
        for message in json.loads(reply.read_text())["messages"]:
            assert not re.search(r"\$[A-Za-z_{]", message["content"]), reply
    system = messages(out, 1)[0]["content"]
    assert "ctx.c.exec_se_share" in system and "Hybrid reward structure" in system


def test_no_candidate_is_trained_twice(lere_run):
    codes = [c["code"] for r in lere_run.rounds for c in r["candidates"]]
    keys = [tuple(sorted(parse_weights(code)["global"].items())) + tuple(sorted(parse_weights(code)["local"].items()))
            for code in codes]
    assert len(set(keys)) == len(keys)


def test_offline_designer_edits_follow_the_feedback(lere_run):
    out = lere_run.out
    r1 = json.loads((out / "rounds" / "r1" / "round.json").read_text())
    notes = [n for c in r1["candidates"] for n in c["notes"]]
    r0 = json.loads((out / "rounds" / "r0" / "round.json").read_text())
    fb = r0["feedback"]
    if fb["macro"]["per_high"]:
        assert any("high PER_ep" in n for n in notes)
    if fb["micro"]["per_misaligned"]:
        assert any("position error not penalised" in n for n in notes)
    assert all(c["code"].startswith("# Offline designer (rule-based, not an LLM).") for c in r1["candidates"])


def _request(feedback, r=1, c=0):
    return DesignRequest(method="lere", round_index=r, candidate_index=c, n_candidates=3, messages=(),
                         feedback=feedback, seed=0)


def test_offline_designer_rules_are_deterministic():
    from lere.evolution.offline import PLANNER_GENOMES, render_reward

    base = {"name": "b", "code": render_reward(PLANNER_GENOMES[0]), "S_ep": 1.0, "PER_ep": 0.3}
    macro = {"per_high": True, "disparity_high": True, "dominant_component": "global:S_dl", "dominant_share": 0.5,
             "boundary_active": {}}
    d = OfflineDesigner()
    reply = d.propose(_request({"base": base, "macro": macro}))
    assert reply == d.propose(_request({"base": base, "macro": macro})) and not reply.is_llm
    w = parse_weights(extract_reward_code(reply.text).code)
    assert "P_F" not in w["local"] and w["local"]["P_C_F"] == pytest.approx(-0.7 * 1.2)
    assert w["local"]["B_exec_SE"] > 0  # disparity + high PER: a flight-coupled SE contribution
    failed = {"name": "f", "passed": False, "culprits": ["local:P_c", "global:S_dl"],
              "code": render_reward(PLANNER_GENOMES[0])}
    repaired = parse_weights(extract_reward_code(d.propose(_request({"base": base, "logic": [failed]}, c=2)).text).code)
    assert repaired["local"]["P_c"] == pytest.approx(-0.5) and repaired["global"]["S_dl"] == pytest.approx(1.3 * 1.2)
    codes = {d.propose(_request(None, r=0, c=c)).text for c in range(6)}
    assert len(codes) == 6  # planner templates, then jittered ones
    # a reward that was already trained is never proposed again
    first = extract_reward_code(reply.text).code
    again = d.propose(_request({"base": base, "macro": macro, "tried": [first], "stagnation": 2}))
    assert parse_weights(extract_reward_code(again.text).code) != w and "already trained" in again.text
    assert set(parse_weights(extract_reward_code(again.text).code)["local"]) == set(w["local"])  # same terms


def test_eureka_run_has_no_rlac_and_replaces_the_history(tmp_path, bank):
    res = run_eureka(tiny_config(), tmp_path / "eu", seed=0, progress=False, trainer=SELECTION_TRAINER)
    assert res.method == "eureka" and res.accounting["candidates"] == 4
    assert res.accounting["rlac_checked"] == 0 and res.accounting["rlac_pass_rate"] is None
    assert not (res.out / "bank").exists()
    user = messages(res.out, 1)[1]["content"]
    assert "Reward reflection" in user and "Micro feedback" not in user and "History context" not in user


def test_ablation_switches_remove_feedback_and_context(tmp_path, bank):
    cfg = tiny_config(iterations=2, candidates=1, micro=False, macro=False, context=False)
    res = run_lere(cfg, tmp_path / "abl", seed=0, progress=False, trainer=SELECTION_TRAINER, bank=bank)
    user = messages(res.out, 2)[1]["content"]
    assert "Micro feedback" not in user and "Macro feedback" not in user and "Logic feedback" in user
    assert "Round 1" in user and "Round 0" not in user  # w/o context: only the current-iteration feedback
    assert len(res.per_round_best) == 3


def test_existing_run_needs_resume_and_same_config(lere_run):
    with pytest.raises(FileExistsError, match="resume"):
        run_lere(tiny_config(), lere_run.out, progress=False, trainer=SELECTION_TRAINER)
    with pytest.raises(ValueError, match="config differs"):
        run_lere(tiny_config(candidates=3), lere_run.out, resume=True, progress=False, trainer=SELECTION_TRAINER)
    res = run_lere(tiny_config(), lere_run.out, resume=True, progress=False, trainer=SELECTION_TRAINER)
    assert res.best_code == lere_run.best_code  # a finished run resumes to the same result, redoing nothing


def test_a_run_of_a_retired_trainer_is_refused_with_the_reason(lere_run, tmp_path):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(lere_run.out, old)
    meta = json.loads((old / "run.json").read_text())
    (old / "run.json").write_text(json.dumps({**meta, "trainer": "lere.evolution.training:train_candidate"}))
    with pytest.raises(ValueError, match="earlier version's trainer.*start a new run"):
        run_lere(tiny_config(), old, resume=True, progress=False, trainer=SELECTION_TRAINER)
    with pytest.raises(ValueError, match="differs from the run's") as caught:
        run_lere(tiny_config(), lere_run.out, resume=True, progress=False, trainer="lere.marl.job:train_and_test")
    assert "earlier version" not in str(caught.value)


KILL_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from test_evolution_loop import tiny_config, SELECTION_TRAINER
from lere.evolution import run_lere
from lere.evolution.bank import collect_bank
if __name__ == "__main__":
    bank = collect_bank(tiny_config(), {bank_dir!r}, seed=0)
    run_lere(tiny_config(), {out!r}, seed=0, resume=True, progress=False, trainer=SELECTION_TRAINER, bank=bank)
"""


def _snapshot(out: Path) -> dict[str, int]:
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in out.rglob("*")
            if p.is_file() and p.name in ("reply.json", "screen.json", "result.json", "round.json", "reward.py")}


def test_resume_after_a_kill_redoes_nothing_that_finished(tmp_path, lere_run, bank, bank_dir):
    out = tmp_path / "killed"
    script = tmp_path / "run.py"
    script.write_text(KILL_SCRIPT.format(tests=str(Path(__file__).parent), out=str(out), bank_dir=str(bank_dir)))
    proc = subprocess.Popen([sys.executable, str(script)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    target = out / "rounds" / "r0" / "c0" / "job" / "result.json"
    deadline = time.time() + 240
    while not target.is_file() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.1)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.killpg(proc.pid, signal.SIGKILL)  # the run and its training workers, mid-round
    proc.wait()
    before = _snapshot(out)
    assert before and not (out / "result.json").exists()
    res = run_lere(tiny_config(), out, seed=0, resume=True, progress=False, trainer=SELECTION_TRAINER, bank=bank)
    after = _snapshot(out)
    assert all(after[k] == v for k, v in before.items())  # finished steps were not redone
    assert res.best_code == lere_run.best_code and res.best_metrics == lere_run.best_metrics
    assert res.per_round_best == lere_run.per_round_best


def test_openai_designer_in_the_loop_with_a_local_server(tmp_path, bank, monkeypatch):
    from test_evolution_designer import ChatServer

    with ChatServer(["good", "nocode", "500", "good", "truncated"]) as server:
        cfg = tiny_config(designer="openai", base_url=server.url, model="local", retry_backoff=0.01,
                          request_timeout=5.0, max_queries=20)
        monkeypatch.setenv("OPENAI_API_KEY", "test-key")
        res = run_lere(cfg, tmp_path / "llm", seed=0, progress=False, trainer=SELECTION_TRAINER, bank=bank)
    a = res.accounting
    assert res.is_llm and a["llm_queries"] == 5 and a["generated"] == 4
    assert a["executable"] == 2 and a["executability_rate"] == 0.5
    assert a["prompt_tokens"] == 400 and a["completion_tokens"] > 0
    assert len(list((res.out / "llm").glob("request_*.json"))) == 5
    stages = [c["screen_stage"] for r in res.rounds for c in r["candidates"]]
    assert stages == [None, "no_code", None, "truncated"]
    assert "Executability feedback" in messages(res.out, 1)[1]["content"]


def test_budget_exhaustion_stops_cleanly(tmp_path, bank, monkeypatch):
    from test_evolution_designer import ChatServer

    with ChatServer(["nocode"] * 5) as server:  # nothing trains: this is about the designer's budget
        cfg = tiny_config(designer="openai", base_url=server.url, model="local", max_queries=3)
        monkeypatch.setenv("OPENAI_API_KEY", "test-key")
        res = run_lere(cfg, tmp_path / "budget", seed=0, progress=False, trainer=SELECTION_TRAINER, bank=bank)
        assert res.status == "budget_exhausted" and res.accounting["llm_queries"] == 3
        assert len(res.rounds) == 2 and res.rounds[1]["counts"]["generated"] == 1
        again = run_lere(cfg, tmp_path / "budget", seed=0, resume=True, progress=False, trainer=SELECTION_TRAINER,
                         bank=bank)
    assert again.status == "budget_exhausted" and len(again.rounds) == 2 and len(server.requests) == 3
    assert not (tmp_path / "budget" / "rounds" / "r2").exists()


@pytest.mark.slow
def test_cli_smoke_preset_end_to_end_with_maddpg(tmp_path):
    from lere.cli import main

    assert main(["evolve", "--preset", "smoke", "--out", str(tmp_path / "smoke"), "--quiet"]) == 0
    res = load_result(tmp_path / "smoke")
    assert res.best_code is not None and (res.best_policy_dir / "checkpoint.pt").is_file()
    assert main(["evolve", "--resume", str(tmp_path / "smoke"), "--quiet"]) == 0


def test_cli_argument_errors(tmp_path, capsys, monkeypatch):
    from lere.cli import main

    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    assert main(["evolve", "--designer", "openai", "--out", str(tmp_path / "k")]) == 2
    assert "OPENAI_API_KEY" in capsys.readouterr().err and not (tmp_path / "k").exists()

    assert main(["evolve", "--resume", str(tmp_path / "nothing")]) == 2
    assert "no evolution run" in capsys.readouterr().err
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "run.json").write_text("{}")
    assert main(["evolve", "--resume", str(tmp_path / "r"), "--no-micro"]) == 2
    assert "--no-micro" in capsys.readouterr().err
    assert main(["evolve", "--preset", "smoke"]) == 2
    assert "--out" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_smoke_preset_resumes_after_a_kill_mid_training(tmp_path):
    from lere.cli import main

    out = tmp_path / "killed"
    lere = Path(sys.executable).with_name("lere")
    proc = subprocess.Popen([str(lere), "evolve", "--preset", "smoke", "--out", str(out), "--quiet"],
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 300
    while not list(out.glob("rounds/r0/c*/job/train/checkpoint.pt")) and proc.poll() is None \
            and time.time() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
    os.killpg(proc.pid, signal.SIGKILL)  # MADDPG workers included, mid-training
    proc.wait()
    assert not (out / "result.json").exists()
    assert main(["evolve", "--resume", str(out), "--quiet"]) == 0
    res = load_result(out)
    assert res.accounting["trained"] == 4 and res.best_code is not None


def _closed_port_url() -> str:
    import socket

    with socket.socket() as s:  # a port nobody listens on once the socket is closed
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"


def test_dead_endpoint_fails_the_run_counts_no_queries_and_resume_asks_again(tmp_path, bank, monkeypatch):
    from test_evolution_designer import ChatServer

    monkeypatch.setenv("OPENAI_API_KEY", "test-key")
    out = tmp_path / "dead"
    cfg = tiny_config(designer="openai", base_url=_closed_port_url(), model="local", max_retries=1,
                      retry_backoff=0.0, request_timeout=5.0, iterations=0)
    res = run_lere(cfg, out, seed=0, progress=False, trainer=SELECTION_TRAINER, bank=bank)
    assert res.status == "failed" and "never answered" in res.error and "APIConnectionError" in res.error
    assert res.accounting["llm_queries"] == 0 and json.loads((out / "budget.json").read_text())["queries"] == 0
    assert json.loads((out / "run.json").read_text())["status"] == "failed"
    assert "- status: failed: the designer's endpoint never answered" in (out / "report.md").read_text()
    assert not (out / "rounds" / "r0" / "c0" / "reply.json").exists()
    assert len(list((out / "llm").glob("request_*.json"))) == 2  # both attempts logged, neither charged
    # the server comes up (same config, so the stored base_url must point at it: rewrite it as a user would)
    with ChatServer(["good", "good"]) as server:
        text = (out / "config.toml").read_text().replace(cfg.evolution.base_url, server.url)
        (out / "config.toml").write_text(text)
        cfg2 = tiny_config(designer="openai", base_url=server.url, model="local", max_retries=1,
                           retry_backoff=0.0, request_timeout=5.0, iterations=0)
        again = run_lere(cfg2, out, seed=0, resume=True, progress=False, trainer=SELECTION_TRAINER, bank=bank)
    assert again.status == "complete" and again.error is None and len(server.requests) == 2
    assert again.accounting["llm_queries"] == 2 and again.best_code is not None


def test_near_equal_candidates_are_reported_as_tied(tmp_path):
    from lere.evolution.loop import EvolutionResult, render_report

    best = {"round": 0, "complete": True, "counts": {}, "entry": {"feedback": {}}, "candidates": [],
            "best": {"name": "a", "code": "x = 1\n", "S_ep": 3.10004, "PER_ep": 0.1, "policy_dir": "p",
                     "tied_with": ["b"]}}
    res = EvolutionResult(method="lere", out=tmp_path, designer="offline", is_llm=False, best_name="a",
                          best_code="x = 1\n", best_metrics={"S_ep": 3.10004, "PER_ep": 0.1, "round": 0},
                          best_policy_dir=tmp_path, rounds=[best],
                          accounting={"designer": "offline", "llm_queries": 0, "replies": 0, "prompt_tokens": 0,
                                      "completion_tokens": 0, "total_tokens": 0, "executability_rate": None,
                                      "executable": 0, "generated": 0, "rlac_pass_rate": None, "rlac_passed": 0,
                                      "rlac_checked": 0, "trained": 2, "wall_s": 1.0})
    assert "tied with b: evaluation S_ep within 0.001 bit/s/Hz" in render_report(res)
    # tied because neither training made an update: the report says nothing was learned, not that tests can't tell
    best["best"]["updates"] = {"a": 0, "b": 1}
    text = render_report(res)
    assert "made 1 gradient update(s) at most, so nothing was learned at this budget" in text
    assert "cannot tell apart" not in text


def test_round_best_lists_the_candidates_it_is_tied_with(lere_run):
    from lere.evolution.loop import TIE_S_EP

    for r in lere_run.rounds:
        b = r["best"]
        trained = [c for c in r["candidates"] if c["S_ep"] is not None and c["name"] != b["name"]]
        assert b["tied_with"] == [c["name"] for c in trained if abs(c["S_ep"] - b["S_ep"]) < TIE_S_EP]
