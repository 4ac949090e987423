"""Benchmark of the FM flight kernel (Algorithm 1) against the plain numpy reference, same run.

Prints UAV-steps per second for B = 1, 4, 64, 4096, the time of one 4-UAV slot (4 x N_f steps),
the compiled/reference speed ratio, and the one-off cost of the first call (JIT compile, or the
load from numba's on-disk cache) separately. One process, one thread. Example::

    python benchmarks/bench_flight.py            # or: lere bench flight
    python benchmarks/bench_flight.py --quick
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from lere.config import FlightParams


def _case(b: int, params: FlightParams, seed: int = 0):
    from lere.flight import QuadState

    rng = np.random.default_rng(seed)
    q0 = np.column_stack([rng.uniform(0, 1000, (b, 2)), rng.uniform(60, 190, b)])
    state = QuadState.hover(q0, params, yaw=rng.uniform(-np.pi, np.pi, b))
    q_tgt = q0 + rng.uniform([-50, -50, -15], [50, 50, 15], (b, 3))
    return state, q_tgt


def _time(fn, min_time: float, max_reps: int) -> tuple[float, float]:
    """Seconds per call: (median wall time, mean CPU time of this process) over repetitions filling
    about ``min_time``. On a shared machine the CPU time is the kernel's own cost; wall time also
    counts the time other processes held the core."""
    fn()
    t0 = time.perf_counter()
    fn()
    one = time.perf_counter() - t0
    reps = int(max(3, min(max_reps, min_time / max(one, 1e-9))))
    times = []
    c0 = time.process_time()
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), (time.process_time() - c0) / reps


def _fresh_compile_seconds() -> float:
    """Import + first call in a child process with an empty numba cache: the true one-off JIT cost."""
    code = ("import time; t=time.perf_counter(); import numpy as np; from lere.config import FlightParams; "
            "from lere.flight import QuadState, execute_fm; p=FlightParams(disturbance=False); "
            "s=QuadState.hover(np.array([[0.,0.,100.]]), p); execute_fm(s, s.position, p, n_steps=1); "
            "print(time.perf_counter()-t)")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, smaller reference batches")
    args = parser.parse_args(argv)
    params = FlightParams(disturbance=False)
    n = params.n_steps

    t0 = time.perf_counter()
    from lere.flight import execute_fm, execute_fm_reference
    from lere.flight.kernels import fm_kernel
    state, q_tgt = _case(1, params)
    execute_fm(state, q_tgt, params, n_steps=1)
    first = time.perf_counter() - t0
    hits = sum(fm_kernel.stats.cache_hits.values())
    print(f"first call in this process (import + {'load from numba cache' if hits else 'JIT compile'}): "
          f"{first:.2f} s")
    print(f"one-off JIT compile (fresh process, empty cache, import included): {_fresh_compile_seconds():.2f} s")

    min_time = 0.2 if args.quick else 1.0
    print(f"\nN_f = {n} steps of h = {params.step_size} s per slot, no disturbance")
    print("rates in UAV-steps/s from wall time (CPU time of this process in brackets)")
    print(f"{'B':>6} {'compiled':>26} {'numpy reference':>26} {'ratio':>16}")
    for b in (1, 4, 64, 4096):
        state, q_tgt = _case(b, params)
        w_fast, c_fast = _time(lambda: execute_fm(state, q_tgt, params), min_time, 2000)
        # The reference is slow: time a shorter slot at large B and scale per step.
        n_ref = n if (b <= 64 or not args.quick) else 120
        w_ref, c_ref = (t * n / n_ref for t in
                        _time(lambda: execute_fm_reference(state, q_tgt, params, n_steps=n_ref), min_time, 3))
        fast = f"{b * n / w_fast:.3e} [{b * n / c_fast:.3e}]"
        slow = f"{b * n / w_ref:.3e} [{b * n / c_ref:.3e}]"
        ratio = f"{w_ref / w_fast:.1f} [{c_ref / c_fast:.1f}]"
        print(f"{b:>6} {fast:>26} {slow:>26} {ratio:>16}")
        if b == 4:
            slot = (w_fast, c_fast, w_ref)
    print(f"\none 4-UAV slot (4 x {n} steps): compiled {slot[0] * 1e3:.3f} ms wall [{slot[1] * 1e3:.3f} ms CPU], "
          f"numpy reference {slot[2] * 1e3:.1f} ms, ratio {slot[2] / slot[0]:.0f}")
    print("targets: >= 5e6 UAV-steps/s at B >= 64; 4-UAV slot <= 1.5 ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
