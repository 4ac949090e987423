"""Reward evolution: LERE (Algorithm 2, Section VII) and the EUREKA baseline.

    from lere.config import LereConfig
    from lere.evolution import run_lere
    result = run_lere(LereConfig(), "runs/lere", seed=0)      # offline designer unless configured
    print(result.best_name, result.best_metrics, result.accounting["executability_rate"])
    print(result.best_code)                                     # R_opt as code

Designers (``DESIGNERS``): ``openai`` (any OpenAI-compatible chat endpoint) and ``offline`` (a
deterministic rule-based designer, not an LLM). Candidates train through :mod:`lere.jobs` (backends
``local`` processes and ``ray``).
"""

from lere.evolution.designers import (DESIGNERS, Budget, BudgetExceeded, DesignerError, DesignReply, DesignRequest,
                                      OpenAIDesigner, make_designer)
from lere.evolution.extract import Extraction, extract_reward_code
from lere.evolution.history import HistoryContext, RoundEntry
from lere.evolution.loop import run_eureka, run_lere
from lere.evolution.methods import METHODS, EurekaMethod, EvolutionMethod, LereMethod
from lere.evolution.offline import OfflineDesigner
from lere.evolution.records import EvolutionResult, load_result
from lere.evolution.rlac import EpisodeBank, RlacResult, ScreenResult, rlac_check, screen_candidate

__all__ = ["run_lere", "run_eureka", "load_result", "EvolutionResult", "EvolutionMethod", "LereMethod", "EurekaMethod",
           "METHODS", "DESIGNERS", "make_designer", "OpenAIDesigner", "OfflineDesigner", "DesignRequest", "DesignReply",
           "DesignerError", "BudgetExceeded", "Budget", "extract_reward_code", "Extraction", "HistoryContext",
           "RoundEntry", "EpisodeBank", "RlacResult", "ScreenResult", "rlac_check", "screen_candidate"]
