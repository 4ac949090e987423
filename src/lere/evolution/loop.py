"""The LERE loop (Algorithm 2, Section VII) and the EUREKA baseline, over a resumable run directory.

Per round: the designer writes C candidates (one request each: the planner with chain-of-thought in
round 0, reflective evolution with the history context afterwards); each is extracted and screened
(executability, then Eq. (RLAC) on the offline bank); the passing ones train in parallel on the
backend and are evaluated on the same test seeds; the best by evaluation S_ep (ties: lower PER_ep)
is R_i*, whose macro and micro feedback, the round's logic feedback and the RLAC-failed rewards go
into the history context H; the historical best is R_opt. EUREKA (``method="eureka"``): 16
candidates per round over 1 + 5 rounds, Eureka's reward reflection (component values along training),
no RLAC, and the context replaced by the previous round's best each round.

Run directory (every file written atomically, each right after the step that produced it)::

    run.json  config.toml  budget.json  llm/request_*.json  bank/
    rounds/r<i>/c<c>/reply.json   designer reply (or its error) and the messages sent
    rounds/r<i>/c<c>/reward.py    extracted code
    rounds/r<i>/c<c>/screen.json  extraction, executability and RLAC verdicts
    rounds/r<i>/c<c>/job/         trainer output (result.json, train/, eval/)
    rounds/r<i>/round.json        R_i*, feedback (text and data), per-candidate summary
    history.json  result.json  report.md  R_opt.py

``resume=True`` skips every step whose file exists, so a run killed at any point redoes nothing
that finished (a training job killed half-way continues from its last checkpoint). ``run.json``'s
status: running, complete, budget_exhausted, failed (the designer's endpoint never answered; the
unanswered candidates have no reply.json, so a resume asks again) or interrupted (Ctrl-C).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lere.config import LereConfig, load_config, save_config
from lere.evolution.system_prompt import system_message
from lere.evolution.designers import (Budget, BudgetExceeded, Designer, DesignerError, DesignerUnreachable,
                                      DesignRequest, make_designer)
from lere.evolution.extract import extract_reward_code
from lere.evolution.feedback import (evaluation_entry, execution_feedback, logic_feedback, macro_feedback,
                                     micro_feedback)
from lere.evolution.history import HistoryContext, RoundEntry
from lere.evolution.methods import EvolutionMethod, make_method
from lere.evolution.records import RUN_FORMAT, TIE_S_EP, Candidate, EvolutionResult, load_result, read_json
from lere.evolution.report import candidates_csv, plot_rounds, render_report
from lere.evolution.rlac import EpisodeBank, ScreenResult, screen_candidate
from lere.interrupts import caused_by_ctrl_c
from lere.io import FolderInUse, atomic_write_json, atomic_write_text
from lere.jobs import TrainJob, check_backend, keyed_config, run_jobs, save_result, stored_result
from lere.marl.job import TRAINER

__all__ = ["EvolutionResult", "run_lere", "run_eureka", "load_result", "RUN_FORMAT"]

log = logging.getLogger("lere.evolution")
# candidate trainers of versions before the one train-then-test job (docs/design.md "Training jobs")
_RETIRED_TRAINERS = ("lere.evolution.training:train_candidate",)


def _designer_label(designer: Designer) -> str:
    return designer.name if designer.is_llm else f"{designer.name} (rule-based, not an LLM)"


@dataclass
class _Run:
    config: LereConfig
    out: Path
    seed: int
    designer: Designer
    budget: Budget
    progress: bool
    trainer: str
    device: str = "cpu"
    history: HistoryContext = field(default_factory=HistoryContext)
    bank: EpisodeBank | None = None
    wall_before: float = 0.0
    started: float = field(default_factory=time.time)
    method: EvolutionMethod = field(init=False)

    def __post_init__(self) -> None:
        self.method = make_method(self.config.evolution)

    # ---- bookkeeping -------------------------------------------------------------------------
    @property
    def evo(self) -> Any:
        return self.config.evolution

    def wall(self) -> float:
        return self.wall_before + time.time() - self.started

    def save_run_json(self, status: str) -> None:
        atomic_write_json(self.out / "run.json", {
            "format": RUN_FORMAT, "method": self.method.name, "seed": self.seed, "designer": self.designer.name,
            "designer_label": _designer_label(self.designer), "is_llm": self.designer.is_llm,
            "trainer": self.trainer, "status": status, "wall_s": self.wall()})

    def candidate_name(self, r: int, c: int) -> str:
        return f"reward_init_{c + 1}" if r == 0 else f"reward_iter{r}_{c + 1}"

    # ---- design --------------------------------------------------------------------------------
    def system(self) -> str:
        return system_message(self.config.scenario, self.evo.motion)

    def _prev(self, r: int) -> dict[str, Any] | None:
        return None if r == 0 else read_json(self.out / "rounds" / f"r{r - 1}" / "round.json")

    def _structured_feedback(self, r: int) -> dict[str, Any] | None:
        prev = self._prev(r)
        if prev is None:
            return None
        tried = [c["code"] for i in range(r) for c in self._prev(i + 1)["candidates"] if c["code"] is not None]
        opt = self.history.opt
        # rounds since R_opt last improved (0: the last round produced it)
        stagnation = 0 if opt is None else r - 1 - opt.round_index
        return self.method.structured_feedback(prev, self.history, tried, stagnation)

    def design(self, r: int, cands: list[Candidate]) -> bool:
        """Replies for every candidate without one; False when the budget stopped the round."""
        n = len(cands)
        system = None
        feedback = None
        for cand in cands:
            path = cand.folder / "reply.json"
            if path.is_file():
                cand.reply = read_json(path)
                continue
            if system is None:
                system = self.system()
                feedback = self._structured_feedback(r)
            messages = ({"role": "system", "content": system},
                        {"role": "user", "content": self.method.user_message(r, cand.index, n, self._prev(r),
                                                                             self.history)})
            request = DesignRequest(method=self.method.name, round_index=r, candidate_index=cand.index, n_candidates=n,
                                    messages=messages, feedback=feedback, seed=self.seed)
            try:
                reply = self.designer.propose(request)
                record = {"ok": True, **reply.to_json()}
            except BudgetExceeded as exc:
                log.warning("designer budget exhausted in round %d: %s", r, exc)
                return False
            except DesignerUnreachable:
                raise  # no reply.json: the candidate is asked again on --resume
            except DesignerError as exc:
                log.warning("designer failed on %s: %s", cand.name, exc)
                record = {"ok": False, "error": str(exc), "attempts": exc.attempts,
                          "prompt_tokens": exc.prompt_tokens, "completion_tokens": exc.completion_tokens,
                          "designer": self.designer.name, "is_llm": self.designer.is_llm}
            record["messages"] = list(messages)
            atomic_write_json(path, record)
            cand.reply = record
        return True

    # ---- screening -----------------------------------------------------------------------------
    def check_records(self) -> list[Any] | None:
        from lere.rewards.loader import default_check_records

        if self.bank is None:
            return None
        return default_check_records() + self.bank.check_steps(1)

    def screen(self, cands: list[Candidate]) -> None:
        records = None
        for cand in cands:
            if cand.reply is None or not cand.reply["ok"]:
                continue
            path = cand.folder / "screen.json"
            if path.is_file():
                cand.screen = read_json(path)
            else:
                ext = extract_reward_code(cand.reply["text"], cand.reply["finish_reason"])
                extraction = {"stage": ext.stage, "reason": ext.reason, "blocks": ext.blocks}
                if not ext.ok:
                    result = ScreenResult(False, ext.stage, ext.reason)
                else:
                    atomic_write_text(cand.folder / "reward.py", ext.code)
                    if records is None:
                        records = self.check_records()
                    result = screen_candidate(ext.code, cand.name, self.bank, self.evo.rlac_well_fraction,
                                              run_rlac=self.method.rlac, check_records=records)
                cand.screen = {"extraction": extraction, **result.to_json()}
                atomic_write_json(path, cand.screen)
            if (cand.folder / "reward.py").is_file():
                cand.code = (cand.folder / "reward.py").read_text(encoding="utf-8")

    # ---- training ------------------------------------------------------------------------------
    def train(self, cands: list[Candidate]) -> None:
        jobs = []
        for cand in cands:
            if cand.screen is None or not cand.screen["passed"]:
                continue
            job = TrainJob(name=cand.name, trainer=self.trainer, reward_code=cand.code, config=self.config,
                           seed=self.seed, episodes=self.evo.train_episodes, eval_episodes=self.evo.eval_episodes,
                           eval_seed=self.config.maddpg.eval_seed, out=str(cand.folder / "job"),
                           motion=self.evo.motion, device=self.device)
            # a failed candidate's verdict is kept: later rounds' feedback was built on it
            cand.outcome = stored_result(job)
            if cand.outcome is None:
                jobs.append((cand, job))
        if not jobs:
            return
        if self.evo.relabel:
            self._train_shared(jobs)
            return
        log.info("training %d candidate(s) on the %s backend (%d worker(s))", len(jobs), self.evo.backend,
                 self.evo.workers)
        from lere.progress import progress_bar

        bar = progress_bar(total=len(jobs), desc="train candidates", unit="job", disable=not self.progress)

        def done(job: TrainJob, result: Mapping[str, Any]) -> None:
            bar.update(1)
            log.info("%s: %s%s", job.name, result["status"],
                     f" S_ep {result['S_ep']:.4g} PER_ep {result['PER_ep']:.4g}" if result["status"] == "ok" else
                     f" ({str(result.get('error', ''))[:200]})")
            self.save_run_json("running")

        try:
            results = run_jobs([j for _, j in jobs], self.evo.backend, self.evo.workers, self.evo.job_timeout,
                               self.evo.address, on_done=done)
        finally:
            bar.close()
        for (cand, _), result in zip(jobs, results):
            cand.outcome = result

    def _train_shared(self, jobs: list[tuple[Candidate, TrainJob]]) -> None:
        """One group job: the candidates share relabelled transitions (``evolution.relabel``)."""
        from lere.evolution.relabel import GROUP_TRAINER

        first = jobs[0][1]
        group = dataclasses.replace(first, name=f"shared-{'-'.join(c.name for c, _ in jobs)}", reward_code="",
                                    out=str(jobs[0][0].folder.parent / "shared"), trainer=GROUP_TRAINER,
                                    members=tuple((c.name, j.reward_code, j.out) for c, j in jobs))
        log.info("training %d candidate(s) on shared, relabelled transitions (%s backend)", len(jobs),
                 self.evo.backend)
        (result,) = run_jobs([group], self.evo.backend, 1, self.evo.job_timeout * len(jobs), self.evo.address)
        for (cand, job), member in zip(jobs, result.get("members") or [None] * len(jobs)):
            outcome = member if result["status"] == "ok" else {
                "name": cand.name, "status": result["status"], "error": f"shared group: {result.get('error')}",
                "wall_s": result.get("wall_s")}
            cand.outcome = save_result(job, {**outcome, "wall_s": result.get("wall_s")})
        self.save_run_json("running")

    # ---- feedback and selection ----------------------------------------------------------------
    def summarize(self, r: int, cands: list[Candidate]) -> dict[str, Any]:
        from lere.record import EpisodeRecord
        from lere.rewards import reward_from_code

        ok = [c for c in cands if c.outcome is not None and c.outcome["status"] == "ok"]
        best = max(ok, key=lambda c: (c.outcome["S_ep"], -c.outcome["PER_ep"], -c.index)) if ok else None
        fb: dict[str, Any] = {"execution": [], "logic": []}
        rlac_failed = []
        for c in cands:
            s = c.screen
            if s is None:
                continue
            if not s["executable"]:
                fb["execution"].append(execution_feedback(c.name, s["stage"], s["reason"], s["line"]))
            elif s["rlac"] is not None and not s["rlac"]["passed"]:
                data = logic_feedback(c.name, ScreenResult.from_json(s).rlac, self.bank)
                fb["logic"].append({**data, "code": c.code})
                rlac_failed.append({"name": c.name, "code": c.code,
                                    "reason": f"RLAC margin {s['rlac']['margin']:.4g} <= 0"})
        texts: dict[str, str] = {}
        if fb["execution"]:
            texts["execution"] = "\n".join(e["text"] for e in fb["execution"])
        best_record = None
        if best is not None:
            o = best.outcome
            if best.screen["rlac"] is not None and not fb["logic"]:
                fb["logic"].append({**logic_feedback(best.name, ScreenResult.from_json(best.screen).rlac, self.bank),
                                    "code": best.code})
            reward = reward_from_code(best.code, name=best.name)
            evaluations = [evaluation_entry(row, reward.weights) for row in o.get("evaluations", [])]
            if evaluations:
                fb["macro"] = macro_feedback(best.name, evaluations, self.evo.train_episodes,
                                             self.config.scenario.n_uavs)
                texts["macro"] = fb["macro"]["text"]
                fb.update(self.method.reflection(best.name, evaluations))
            records = [EpisodeRecord.load(best.folder / "job" / p) for p in o.get("eval_records", [])]
            if records:
                fb["micro"] = micro_feedback(best.name, reward, records, self.evo.micro_samples)
                texts["micro"] = fb["micro"]["text"]
            best_record = {"name": best.name, "code": best.code, "S_ep": o["S_ep"], "PER_ep": o["PER_ep"],
                           "policy_dir": str(best.folder / "job" / o.get("policy_dir", "train")),
                           "tied_with": [c.name for c in ok if c is not best
                                         and abs(c.outcome["S_ep"] - o["S_ep"]) < TIE_S_EP]}
            # how many gradient updates the tied trainings made: none to speak of means nothing was learned
            best_record["updates"] = {c.name: c.outcome.get("updates") for c in ok
                                      if c is best or c.name in best_record["tied_with"]}
        if fb["logic"]:
            texts["logic"] = "\n".join(d["text"] for d in fb["logic"])
        b = best_record or {}
        entry = RoundEntry(r, b.get("name"), b.get("code"), b.get("S_ep"), b.get("PER_ep"), texts, tuple(rlac_failed))
        generated = [c for c in cands if c.reply is not None and c.reply["ok"]]
        executable = [c for c in generated if c.screen is not None and c.screen["executable"]]
        counts = {"candidates": len(cands), "generated": len(generated), "executable": len(executable),
                  "rlac_checked": sum(1 for c in executable if c.screen["rlac"] is not None),
                  "rlac_passed": sum(1 for c in executable if c.screen["rlac"] is not None and c.screen["rlac"]["passed"]),
                  "trained": len(ok)}
        return {"round": r, "complete": True, "best": best_record, "counts": counts, "feedback": fb,
                "entry": entry.to_json(), "candidates": [c.summary() for c in cands]}

    # ---- the loop ------------------------------------------------------------------------------
    def run(self) -> EvolutionResult:
        evo = self.evo
        n_rounds, per_round = evo.rounds + 1, evo.per_round
        log.info("%s evolution: %d round(s) x %d candidate(s), designer %s", self.method.name.upper(), n_rounds,
                 per_round, _designer_label(self.designer))
        hist_path = self.out / "history.json"
        if hist_path.is_file():
            self.history = HistoryContext.from_json(read_json(hist_path))
        if self.method.rlac and self.bank is None:
            from lere.evolution.bank import collect_bank

            self.bank = collect_bank(self.config, self.out / "bank", seed=self.seed, progress=self.progress)
        status, error = "complete", None
        for r in range(n_rounds):
            rdir = self.out / "rounds" / f"r{r}"
            if (rdir / "round.json").is_file():
                continue
            cands = [Candidate(c, self.candidate_name(r, c), rdir / f"c{c}") for c in range(per_round)]
            try:
                finished = self.design(r, cands)
            except DesignerUnreachable as exc:
                log.warning("designer unreachable in round %d: %s", r, exc)
                status, error = "failed", f"the designer's endpoint never answered in round {r}: {exc}"
                break
            self.save_run_json("running")
            if not finished and not any(c.reply is not None for c in cands):
                status = "budget_exhausted"  # nothing was generated: leave no empty round behind
                break
            self.screen(cands)
            self.save_run_json("running")
            self.train(cands)
            record = self.summarize(r, cands)
            self.history.append(RoundEntry.from_json(record["entry"]))
            atomic_write_json(hist_path, self.history.to_json())
            atomic_write_json(rdir / "round.json", record)
            self.save_run_json("running")
            b = record["best"]
            log.info("round %d: %s", r, "nothing trained" if b is None else
                     f"R_{r}* = {b['name']} (S_ep {b['S_ep']:.4g}, PER_ep {b['PER_ep']:.4g})")
            if not finished:
                status = "budget_exhausted"
                break
        result = self.result(status, error)
        self.save_run_json(result.status)
        atomic_write_json(self.out / "result.json", result.to_json())
        atomic_write_text(self.out / "report.md", render_report(result))
        atomic_write_text(self.out / "candidates.csv", candidates_csv(result))
        plot_rounds(result, self.out / "evolution.png")
        if result.best_code is not None:
            atomic_write_text(self.out / "R_opt.py", result.best_code)
        return result

    def result(self, status: str, error: str | None = None) -> EvolutionResult:
        rounds = []
        for rdir in sorted((self.out / "rounds").glob("r*"), key=lambda p: int(p.name[1:])):
            if (rdir / "round.json").is_file():
                rounds.append(read_json(rdir / "round.json"))
        if status == "complete" and any(c["designer_ok"] is None for r in rounds for c in r["candidates"]):
            status = "budget_exhausted"  # some candidate was never requested (also after a resume)
        opt = self.history.opt
        best = None
        if opt is not None:
            best = next(r["best"] for r in rounds if r["round"] == opt.round_index)
        totals = {k: sum(r["counts"][k] for r in rounds) for k in
                  ("candidates", "generated", "executable", "rlac_checked", "rlac_passed", "trained")}
        # the budget counts every request sent, retries and replies of an interrupted step included
        prompt = self.budget.prompt_tokens if self.designer.is_llm else 0
        completion = self.budget.completion_tokens if self.designer.is_llm else 0
        accounting = {
            "designer": _designer_label(self.designer), "is_llm": self.designer.is_llm,
            "llm_queries": self.budget.queries if self.designer.is_llm else 0,
            "replies": totals["generated"], "prompt_tokens": prompt, "completion_tokens": completion,
            "total_tokens": prompt + completion, **totals,
            "executability_rate": totals["executable"] / totals["generated"] if totals["generated"] else None,
            "rlac_pass_rate": totals["rlac_passed"] / totals["rlac_checked"] if totals["rlac_checked"] else None,
            "wall_s": self.wall(),
        }
        return EvolutionResult(
            method=self.method.name, out=self.out, designer=self.designer.name, is_llm=self.designer.is_llm,
            best_name=None if best is None else best["name"], best_code=None if best is None else best["code"],
            best_metrics={} if best is None else {"S_ep": best["S_ep"], "PER_ep": best["PER_ep"],
                                                  "round": opt.round_index},
            best_policy_dir=None if best is None else Path(best["policy_dir"]), rounds=rounds,
            accounting=accounting, status=status, error=error)


def _start(config: LereConfig, out: Path, seed: int, resume: bool, designer: Designer | None, progress: bool,
           trainer: str, method: str, bank: EpisodeBank | None, device: str) -> EvolutionResult:
    if config.evolution.method != method:
        config = dataclasses.replace(config, evolution=dataclasses.replace(config.evolution, method=method))
    out = Path(out)
    run_json = out / "run.json"
    wall_before = 0.0
    if run_json.is_file():
        meta = read_json(run_json)
        if meta.get("format") != RUN_FORMAT:
            raise ValueError(f"{run_json}: not an evolution run (format {meta.get('format')!r})")
        if not resume:
            raise FolderInUse(f"{str(out)!r} already holds an evolution run; pass resume=True (--resume) to "
                                  "continue it or choose another --out")
        stored = load_config(out / "config.toml")
        if keyed_config(stored) != keyed_config(config):  # the backend and worker count may change
            raise ValueError(f"config differs from the one stored in {str(out / 'config.toml')!r}; resume with the "
                             "same configuration (lere evolve --resume RUN reads the stored one)")
        if meta["seed"] != seed:
            raise ValueError(f"seed={seed} differs from the run's seed={meta['seed']}")
        if meta.get("trainer", trainer) != trainer:
            gone = meta["trainer"] in _RETIRED_TRAINERS
            raise ValueError(f"trainer {trainer!r} differs from the run's {meta['trainer']!r}" + (
                " (an earlier version's trainer, replaced by lere.marl.job:train_and_test with another result "
                "schema: start a new run)" if gone else ""))
        wall_before = float(meta.get("wall_s", 0.0))
    elif out.is_dir() and any(out.iterdir()):
        raise FolderInUse(f"{str(out)!r} is not empty and holds no evolution run; choose another --out")
    check_backend(config.evolution.backend)
    # the designer first: a missing API key must not leave a half-made run directory behind
    budget = Budget.for_config(config.evolution, out / "budget.json")
    if designer is None:
        designer = make_designer(config.evolution, budget, out / "llm")
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "config.toml").is_file():
        save_config(config, out / "config.toml")
    run = _Run(config=config, out=out, seed=seed, designer=designer, budget=budget, progress=progress,
               trainer=trainer, device=device, bank=bank, wall_before=wall_before)
    run.save_run_json("running")
    try:
        return run.run()
    except KeyboardInterrupt:
        run.save_run_json("interrupted")  # every finished step is on disk; --resume continues from there
        raise
    except Exception as exc:
        if caused_by_ctrl_c(exc):         # a Ctrl-C inside a compiled call arrives wrapped
            run.save_run_json("interrupted")
            raise KeyboardInterrupt from exc
        raise


def run_lere(config: LereConfig, out: str | Path, seed: int = 0, resume: bool = False,
             designer: Designer | None = None, progress: bool = True, *, trainer: str = TRAINER,
             bank: EpisodeBank | None = None, device: str = "cpu") -> EvolutionResult:
    """LERE (Algorithm 2): I = ``evolution.iterations`` rounds after the initial one, C = ``candidates``.

    ``designer`` overrides ``config.evolution.designer``; ``trainer`` ("module:function") replaces
    MADDPG (tests); ``bank`` replaces the collected RLAC bank; ``device`` is the torch device candidates
    train on (not part of the run: a resume may change it). The ablation switches are
    ``config.evolution.macro / micro / logic / context``.
    """
    return _start(config, Path(out), seed, resume, designer, progress, trainer, "lere", bank, device)


def run_eureka(config: LereConfig, out: str | Path, seed: int = 0, resume: bool = False,
               designer: Designer | None = None, progress: bool = True, *,
               trainer: str = TRAINER, device: str = "cpu") -> EvolutionResult:
    """The EUREKA baseline: ``eureka_candidates`` (16) per round over 1 + ``eureka_iterations`` (5) rounds."""
    return _start(config, Path(out), seed, resume, designer, progress, trainer, "eureka", None, device)
