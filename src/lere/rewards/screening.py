"""Screening of reward code text, cheapest stage first, and its restricted execution.

Stages (the ``stage`` of :class:`RewardRejected`): ``extract`` (markdown fences, size), ``syntax``
(``ast.parse``), ``static`` (allow-listed imports, names, attributes and statements), ``weights`` (a
literal ``WEIGHTS`` with finite values of magnitude at most :data:`MAX_WEIGHT`), ``signature``
(``global_terms(ctx)`` / ``local_terms(ctx)``), then,
``runtime``, ``timeout``, ``memory`` and ``output`` (keys matching the weights, finite floats and (M,)
arrays, every value and weighted reward within :data:`MAX_REWARD`), in the reward's worker process
(:mod:`lere.rewards.sandbox`).

The static rules are the first layer under the restricted execution (in the reward's worker, docs/design.md
"Reward sandbox"; in-process for the project's own rewards): no name or attribute that
starts with ``_`` (so no ``__class__`` walk, no ``ctx._ctx``), no ``eval``/``exec``/``open``/``getattr``
..., imports of ``numpy`` and ``math`` only, no numpy file, ctypes or global-state entry points
(``np.load``, ``np.ctypeslib``, ``np.seterr``, ``arr.setflags`` ...), no attribute named like a stdlib
module (numpy's submodules carry ``os``, ``builtins``, ``operator`` ... as attributes), no classes, ``global``,
generators or async code, no bare ``except`` or ``BaseException`` (so the time limit, a
``BaseException``, cannot be swallowed), no assignment to or deletion of an attribute (``np.log2 = ...``)
and no item assignment into one (``np.typecodes[...] = ...``), and no integer literal beyond
:data:`MAX_INT_LITERAL`. ``WEIGHTS`` may not repeat a key.
"""

from __future__ import annotations

import ast
import builtins
import math
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from lere.rewards.module import parse_reward_module

__all__ = ["RewardRejected", "STAGES", "ScreenedCode", "extract_code", "fenced_blocks", "PYTHON_TAGS", "screen_static",
           "exec_restricted", "check_terms", "check_magnitudes", "MAX_CODE_CHARS", "MAX_TERMS", "MAX_WEIGHT",
           "MAX_REWARD", "RETURN_STEPS", "MAX_INT_LITERAL"]

STAGES = ("extract", "syntax", "static", "weights", "signature", "runtime", "timeout", "memory", "output")
MAX_CODE_CHARS = 50_000
"""longest reward code accepted (characters)"""
MAX_TERMS = 32
"""most global + local terms a reward may declare"""
MAX_WEIGHT = 1e6
"""largest weight magnitude |w| accepted; the built-in rewards' weights are below 10, and a weight of
1e300 keeps each step finite while an episode's return and the critic's squared TD error overflow"""
RETURN_STEPS = 1_000_000
"""steps a reward may be summed over (an episode's return; the horizon 1/(1 - gamma) of gamma = 0.999999)
before squaring (the critic's TD error)"""
MAX_REWARD = 1e9
"""largest magnitude of a term value and of a per-agent reward: summed over :data:`RETURN_STEPS` steps
(1e15) and squared (1e30) it stays finite in float32 (largest 3.4e38), the replay buffer's and the
critic's type"""
MAX_INT_LITERAL = 2**63
"""largest magnitude of an integer literal; beyond int64 numpy cannot hold it and float() may overflow"""

ALLOWED_MODULES = frozenset({"numpy", "math"})
FORBIDDEN_NAMES = frozenset({
    "eval", "exec", "compile", "open", "input", "breakpoint", "help", "exit", "quit", "globals", "locals",
    "vars", "dir", "getattr", "setattr", "delattr", "hasattr", "type", "object", "super", "memoryview",
    "classmethod", "staticmethod", "property", "id", "print", "BaseException", "SystemExit",
    "KeyboardInterrupt", "GeneratorExit",
})
FORBIDDEN_ATTRS = frozenset({
    "load", "loads", "save", "savez", "savez_compressed", "savetxt", "loadtxt", "genfromtxt", "fromfile",
    "tofile", "fromregex", "memmap", "dump", "dumps", "ctypes", "ctypeslib", "lib", "f2py", "distutils",
    "testing", "random", "os", "sys", "format", "format_map", "seterr", "seterrcall", "setbufsize",
    "set_printoptions", "printoptions", "info", "source", "show_config", "show_runtime", "DataSource",
    "setflags", "flags", "gi_frame", "gi_code", "f_globals", "f_locals", "f_back", "f_builtins",
    "cr_frame", "tb_frame", "tb_next", "mro", "system", "popen", "exec", "eval", "compile", "open",
    "import_module", "getattr", "setattr", "delattr", "add_docstring", "add_newdoc", "add_newdoc_ufunc",
    "set_string_function", "seterrobj", "set_numeric_ops",
}) | (frozenset(sys.stdlib_module_names) - frozenset({"array", "copy", "select", "trace", "signal"}))
"""attribute names reward code may not touch; numpy's submodules expose stdlib modules (``builtins``,
``subprocess``, ``operator``, ``inspect`` ...) as attributes, so every stdlib module name is banned except
four numpy functions (``np.array``, ``arr.copy``, ``np.select``, ``np.trace``) and the record field
``ctx.signal`` (no public numpy attribute chain leads to those modules; a test walks them all)"""
_FORBIDDEN_NODES: dict[type, str] = {
    ast.ClassDef: "class definitions are not allowed",
    ast.Global: "'global' is not allowed (rewards are pure functions of the step record)",
    ast.Nonlocal: "'nonlocal' is not allowed (rewards are pure functions of the step record)",
    ast.AsyncFunctionDef: "async code is not allowed",
    ast.Await: "async code is not allowed",
    ast.AsyncFor: "async code is not allowed",
    ast.AsyncWith: "async code is not allowed",
    ast.Yield: "generators are not allowed (return a dict)",
    ast.YieldFrom: "generators are not allowed (return a dict)",
}
_TOP_LEVEL = (ast.Import, ast.ImportFrom, ast.Assign, ast.AnnAssign, ast.FunctionDef)
_SAFE_BUILTINS = (
    "abs", "all", "any", "bool", "dict", "divmod", "enumerate", "filter", "float", "frozenset", "int",
    "isinstance", "len", "list", "map", "max", "min", "pow", "range", "reversed", "round", "set", "slice",
    "sorted", "str", "sum", "tuple", "zip", "Exception", "ArithmeticError", "FloatingPointError",
    "IndexError", "KeyError", "LookupError", "OverflowError", "RuntimeError", "TypeError", "ValueError",
    "ZeroDivisionError", "True", "False", "None",
)
# A fence is a line of its own (indent allowed): ``` and the language tag; the rest of the line is ignored.
_FENCE = re.compile(r"^[ \t]*```[ \t]*([A-Za-z0-9_+-]*)[^\n]*$", re.MULTILINE)
PYTHON_TAGS: tuple[str, ...] = ("python", "py", "python3")


class RewardRejected(ValueError):
    """Reward code failed screening: ``stage`` (one of :data:`STAGES`), ``reason``, ``line`` (1-based or None)."""

    def __init__(self, stage: str, reason: str, line: int | None = None) -> None:
        if stage not in STAGES:
            raise ValueError(f"stage must be one of {list(STAGES)}, got {stage!r}")
        self.stage = stage
        self.reason = reason
        self.line = line
        where = f" (line {line})" if line is not None else ""
        super().__init__(f"reward rejected at stage '{stage}'{where}: {reason}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.stage, self.reason, self.line))


@dataclass(frozen=True)
class ScreenedCode:
    """Code that passed the static stages, with its literal weights."""

    code: str
    weights: dict[str, dict[str, float]]


def fenced_blocks(text: str) -> tuple[list[tuple[str, str]], str | None]:
    """The fenced code blocks of ``text`` in order, as (language tag in lower case, body), and the tag of a
    last block left unclosed (None when every block is closed)."""
    fences = list(_FENCE.finditer(text))
    blocks = [(fences[i].group(1).lower(), text[fences[i].end() + 1:fences[i + 1].start()])
              for i in range(0, len(fences) - 1, 2)]
    return blocks, fences[-1].group(1).lower() if len(fences) % 2 else None


def extract_code(text: Any) -> str:
    """The code of ``text``: the text itself, or the body of its single fenced python (or untagged) block."""
    if not isinstance(text, str):
        raise RewardRejected("extract", f"reward code must be a string, got {type(text).__name__}")
    if "```" in text:
        blocks = [body for tag, body in fenced_blocks(text)[0] if tag in ("", *PYTHON_TAGS)]
        if len(blocks) != 1:
            raise RewardRejected("extract", f"expected exactly one fenced python code block, found {len(blocks)}")
        text = blocks[0]
    if not text.strip():
        raise RewardRejected("extract", "the reward code is empty")
    if len(text) > MAX_CODE_CHARS:
        raise RewardRejected("extract", f"the reward code has {len(text)} characters, at most {MAX_CODE_CHARS} "
                                        "are allowed")
    return text


def _check_node(node: ast.AST) -> None:
    line = getattr(node, "lineno", None)
    reason = _FORBIDDEN_NODES.get(type(node))
    if reason is not None:
        raise RewardRejected("static", reason, line)
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name not in ALLOWED_MODULES:
                raise RewardRejected("static", f"import of '{alias.name}' is not allowed; only numpy and math "
                                               "may be imported", line)
    elif isinstance(node, ast.ImportFrom):
        if node.level != 0 or node.module not in ALLOWED_MODULES:
            raise RewardRejected("static", f"import from '{node.module}' is not allowed; only numpy and math "
                                           "may be imported", line)
        for alias in node.names:
            if alias.name == "*" or alias.name.startswith("_") or alias.name in FORBIDDEN_ATTRS:
                raise RewardRejected("static", f"'from {node.module} import {alias.name}' is not allowed", line)
    elif isinstance(node, ast.Name):
        if node.id.startswith("__") or node.id in FORBIDDEN_NAMES:
            raise RewardRejected("static", f"use of the name '{node.id}' is not allowed", line)
    elif isinstance(node, ast.Attribute):
        if isinstance(node.ctx, (ast.Store, ast.Del)):
            raise RewardRejected("static", f"assigning to or deleting the attribute '.{node.attr}' is not allowed "
                                           "(reward code may not change modules, records or functions)", line)
        if node.attr.startswith("_"):
            raise RewardRejected("static", f"access to the private/dunder attribute '.{node.attr}' is not allowed",
                                 line)
        if node.attr in FORBIDDEN_ATTRS:
            raise RewardRejected("static", f"access to the attribute '.{node.attr}' is not allowed (file, "
                                           "memory, global-state or introspection entry point)", line)
    elif isinstance(node, ast.Subscript) and isinstance(node.ctx, (ast.Store, ast.Del)):
        if isinstance(node.value, ast.Attribute):
            raise RewardRejected("static", f"item assignment into the attribute '.{node.value.attr}' is not "
                                           "allowed (reward code may not change modules or records)", line)
    elif isinstance(node, ast.Constant) and type(node.value) is int and abs(node.value) > MAX_INT_LITERAL:
        value = abs(node.value)
        # str() refuses ints beyond 4300 digits, which a hexadecimal literal can reach
        size = f"{len(str(value))} digits" if value.bit_length() <= 4000 else f"{value.bit_length()} bits"
        raise RewardRejected("static", f"an integer literal of {size} is too large (at most {MAX_INT_LITERAL:.3g} in "
                                       "magnitude)", line)
    elif isinstance(node, ast.ExceptHandler) and node.type is None:
        raise RewardRejected("static", "a bare 'except:' is not allowed; catch specific exceptions", line)
    elif isinstance(node, (ast.FunctionDef, ast.Lambda)):
        args = node.args
        for a in [*args.posonlyargs, *args.args, *args.kwonlyargs, args.vararg, args.kwarg]:
            if a is not None and a.arg.startswith("__"):
                raise RewardRejected("static", f"the parameter name '{a.arg}' is not allowed", line)
        if isinstance(node, ast.FunctionDef) and node.name.startswith("__"):
            raise RewardRejected("static", f"the function name '{node.name}' is not allowed", line)


def _repeated_key(node: ast.AST) -> tuple[Any, int] | None:
    """The first key that a dict display in ``node`` repeats, with its line (a literal dict keeps the last)."""
    for sub in ast.walk(node):
        if isinstance(sub, ast.Dict):
            seen = set()
            for key in sub.keys:
                if isinstance(key, ast.Constant):
                    if key.value in seen:
                        return key.value, key.lineno
                    seen.add(key.value)
    return None


def _literal_weights(node: ast.Assign) -> dict[str, dict[str, float]]:
    line = node.lineno
    repeated = _repeated_key(node.value)
    if repeated is not None:
        raise RewardRejected("weights", f"WEIGHTS repeats the key {repeated[0]!r}; each key may appear once",
                             repeated[1])
    try:
        value = ast.literal_eval(node.value)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        raise RewardRejected("weights", "WEIGHTS must be a literal dict of literal numbers (no names, calls or "
                                        "expressions)", line) from None
    if not isinstance(value, dict) or set(value) != {"global", "local"}:
        raise RewardRejected("weights", "WEIGHTS must be a dict with exactly the keys 'global' and 'local'", line)
    out: dict[str, dict[str, float]] = {}
    for part in ("global", "local"):
        table = value[part]
        if not isinstance(table, dict):
            raise RewardRejected("weights", f"WEIGHTS['{part}'] must be a dict of name -> number", line)
        out[part] = {}
        for name, w in table.items():
            if not isinstance(name, str) or not name.isidentifier():
                raise RewardRejected("weights", f"WEIGHTS['{part}'] key {name!r} must be an identifier string", line)
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w):
                raise RewardRejected("weights", f"WEIGHTS['{part}']['{name}'] = {w!r} must be a finite number", line)
            if abs(w) > MAX_WEIGHT:
                raise RewardRejected("weights", f"WEIGHTS['{part}']['{name}'] = {w!r} is outside the allowed "
                                                f"range [-{MAX_WEIGHT:g}, {MAX_WEIGHT:g}]", line)
            out[part][name] = float(w)
    both = sorted(set(out["global"]) & set(out["local"]))
    if both:
        raise RewardRejected("weights", f"term name(s) {both} appear in both WEIGHTS['global'] and "
                                        "WEIGHTS['local']; names must be distinct", line)
    n_terms = len(out["global"]) + len(out["local"])
    if n_terms == 0:
        raise RewardRejected("weights", "WEIGHTS declares no terms", line)
    if n_terms > MAX_TERMS:
        raise RewardRejected("weights", f"WEIGHTS declares {n_terms} terms, at most {MAX_TERMS} are allowed", line)
    return out


def screen_static(text: Any) -> ScreenedCode:
    """Stages extract, syntax, static, weights and signature; raise :class:`RewardRejected` on the first failure."""
    code = extract_code(text)
    try:
        module = parse_reward_module(code, filename="<reward>")
        tree = module.tree
        compile(tree, "<reward>", "exec")  # compiling is not running; catches what only the compiler sees
    except SyntaxError as exc:
        raise RewardRejected("syntax", f"{exc.msg}", exc.lineno) from None
    except (ValueError, MemoryError, RecursionError) as exc:
        raise RewardRejected("syntax", f"the code cannot be parsed: {type(exc).__name__}") from None
    for node in ast.walk(tree):
        _check_node(node)
    for stmt in tree.body:
        is_docstring = isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
        if not (is_docstring or isinstance(stmt, _TOP_LEVEL)):
            raise RewardRejected("static", f"top-level '{type(stmt).__name__}' statements are not allowed; the "
                                           "module may only import, assign constants and define functions",
                                 stmt.lineno)
    weight_nodes = module.weights
    if not weight_nodes:
        raise RewardRejected("weights", "the module must define WEIGHTS = {'global': {...}, 'local': {...}}")
    if len(weight_nodes) > 1 or len(weight_nodes[0].targets) != 1:
        raise RewardRejected("weights", "WEIGHTS must be assigned exactly once, alone", weight_nodes[-1].lineno)
    weights = _literal_weights(weight_nodes[0])
    for fname in ("global_terms", "local_terms"):
        defs = module.functions.get(fname, ())
        if not defs:
            raise RewardRejected("signature", f"the module must define {fname}(ctx)")
        if len(defs) > 1:
            raise RewardRejected("signature", f"{fname} is defined {len(defs)} times", defs[-1].lineno)
        a = defs[0].args
        n_pos = len(a.posonlyargs) + len(a.args)
        if n_pos != 1 or a.vararg or a.kwarg or a.kwonlyargs or a.defaults:
            raise RewardRejected("signature", f"{fname} must take exactly one parameter (ctx)", defs[0].lineno)
        rebinds = [s for s in tree.body if isinstance(s, (ast.Assign, ast.AnnAssign, ast.Import, ast.ImportFrom))
                   and fname in _bound_names(s)]
        if rebinds:
            raise RewardRejected("signature", f"{fname} is rebound at top level", rebinds[0].lineno)
    return ScreenedCode(code=code, weights=weights)


def _bound_names(stmt: ast.stmt) -> set[str]:
    if isinstance(stmt, (ast.Import, ast.ImportFrom)):
        return {(a.asname or a.name).split(".")[0] for a in stmt.names}
    targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
    return {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}


def restricted_builtins(modules: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The builtins reward code runs with: plain data types and functions, and an import of numpy/math only
    (``modules``: what that import returns by name, by default the real modules)."""
    table = {name: getattr(builtins, name) for name in _SAFE_BUILTINS}
    allowed = dict(modules) if modules is not None else {"numpy": np, "math": math}

    def restricted_import(name: str, globals: Any = None, locals: Any = None, fromlist: Any = (),
                          level: int = 0) -> Any:
        if level != 0 or name not in ALLOWED_MODULES:
            raise ImportError(f"import of '{name}' is not allowed; only numpy and math")
        return allowed[name]

    table["__import__"] = restricted_import
    return table


def exec_restricted(code: str, modules: Mapping[str, Any] | None = None
                    ) -> tuple[Callable[[Any], Any], Callable[[Any], Any]]:
    """Execute screened code with restricted builtins; return its ``(global_terms, local_terms)``.

    ``modules`` are what ``import numpy`` / ``import math`` give the code (the reward worker passes its
    read-only facades). Exceptions of the module body propagate (the caller maps them to a stage).
    """
    namespace: dict[str, Any] = {"__builtins__": restricted_builtins(modules), "__name__": "reward"}
    exec(compile(code, "<reward>", "exec"), namespace)  # noqa: S102 - screened code, restricted builtins
    return namespace["global_terms"], namespace["local_terms"]


def _as_float(value: Any) -> float | None:
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
        return float(value)
    return None


def check_terms(global_out: Any, local_out: Any, weights: Mapping[str, Mapping[str, float]],
                n_uavs: int, finite: bool = True) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Validate the outputs of ``global_terms``/``local_terms`` against the weights; return clean values.

    Raises :class:`RewardRejected` (stage ``output``) naming the offending key. With ``finite=False`` the
    finiteness checks are left to the caller (the hybrid reward checks the weighted total once, which is
    non-finite whenever a component is, and only then calls back here to name the component).
    """
    wg, wl = weights["global"], weights["local"]
    if type(global_out) is not dict:
        raise RewardRejected("output", f"global_terms(ctx) must return a dict, got {type(global_out).__name__}")
    if type(local_out) is not dict:
        raise RewardRejected("output", f"local_terms(ctx) must return a dict, got {type(local_out).__name__}")
    for fname, out, declared, part in (("global_terms", global_out, wg, "global"),
                                       ("local_terms", local_out, wl, "local")):
        if out.keys() != declared.keys():
            missing = sorted(set(declared) - set(out))
            extra = sorted(map(repr, set(out) - set(declared)))
            raise RewardRejected("output", f"{fname}(ctx) keys do not match WEIGHTS['{part}']: missing {missing}, "
                                           f"undeclared [{', '.join(extra)}]")
    g: dict[str, float] = {}
    for name, value in global_out.items():
        f = float(value) if type(value) is float or type(value) is np.float64 else _as_float(value)
        if f is None:
            raise RewardRejected("output", f"global term '{name}' must be a real number, got "
                                           f"{type(value).__name__}")
        if finite and not math.isfinite(f):
            raise RewardRejected("output", f"global term '{name}' is not finite ({f})")
        g[name] = f
    loc: dict[str, np.ndarray] = {}
    for name, value in local_out.items():
        if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (n_uavs,):
            arr = value  # the common case, nothing to convert
        else:
            arr = _as_local(name, value, n_uavs)
        if finite and not np.isfinite(arr).all():
            raise RewardRejected("output", f"local term '{name}' has non-finite entries {arr.tolist()}")
        loc[name] = arr
    return g, loc


def check_magnitudes(global_terms: Mapping[str, float], local_terms: Mapping[str, np.ndarray],
                     total: np.ndarray) -> None:
    """Raise :class:`RewardRejected` (stage ``output``) naming the first term value, or else the weighted
    reward (M,), outside [-:data:`MAX_REWARD`, :data:`MAX_REWARD`] (the values are already checked finite)."""
    why = (f"outside [-{MAX_REWARD:g}, {MAX_REWARD:g}] (summed over {RETURN_STEPS} steps, an episode's return, "
           "and squared, the critic's TD error, a larger value overflows float32)")
    for name, value in global_terms.items():
        if not abs(value) <= MAX_REWARD:
            raise RewardRejected("output", f"global term '{name}' = {value:.3g} is {why}")
    for name, arr in local_terms.items():
        peak = float(np.max(np.abs(arr)))
        if not peak <= MAX_REWARD:
            raise RewardRejected("output", f"local term '{name}' reaches {peak:.3g}, {why}")
    peak = float(np.max(np.abs(total)))
    if not peak <= MAX_REWARD:
        raise RewardRejected("output", f"the weighted reward reaches {peak:.3g}, {why}")


def _as_local(name: str, value: Any, n_uavs: int) -> np.ndarray:
    if not isinstance(value, (np.ndarray, list, tuple)):
        raise RewardRejected("output", f"local term '{name}' must be an array of shape ({n_uavs},), got "
                                       f"{type(value).__name__}")
    if isinstance(value, np.ndarray) and value.dtype.kind not in "iuf":
        raise RewardRejected("output", f"local term '{name}' has dtype {value.dtype}, expected real numbers")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise RewardRejected("output", f"local term '{name}' is not a numeric array") from None
    if arr.shape != (n_uavs,):
        raise RewardRejected("output", f"local term '{name}' has shape {arr.shape}, expected ({n_uavs},)")
    return arr
