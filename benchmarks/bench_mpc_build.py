"""MPC build time and peak memory against the horizons Np and Nc.

    python benchmarks/bench_mpc_build.py                      # the default grid (allowed range)
    python benchmarks/bench_mpc_build.py --np 20,40 --nc 5,10
    python benchmarks/bench_mpc_build.py --timeout 60 --max-memory-gb 4

Writes its table to ``docs/results/mpc_build.md`` (:func:`doc_table.write_table`).

Each point builds ``MpcController(MpcConfig(prediction_horizon=Np, control_horizon=Nc),
VehicleParams(), cache=False)`` in a fresh Python process (no on-disk solver cache, no C code
generation: the CasADi SX build a cold process pays), and reports:

* ``build [s]``: wall time of the constructor (symbolic problem, QP data, conic, warm-up solve);
* ``peak RSS [MB]``: the child's peak resident set size (``ru_maxrss``) minus the same
  process's RSS after the imports, i.e. what the build itself costs.

A child is killed after ``--timeout`` seconds and limited to ``--max-memory-gb`` of address
space, so that probing beyond the allowed range cannot take the machine down; such points
are reported as ``> timeout`` / ``out of memory``. The horizons allowed by
:class:`~sumo_lc.control.config.MpcConfig` are bounded by what this benchmark measures.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

from doc_table import load_average, options_note, write_table

DEFAULT_NP = (4, 10, 20, 30, 40, 50)
DEFAULT_NC = (1, 5, 10)
"""The default grid: the allowed range of MpcConfig (Np in [4, 50], Nc in [1, 10], Nc <= Np)."""


def _rss_mb() -> float:
    """This process's peak RSS so far [MB] (Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def build_once(np_: int, nc: int) -> dict[str, float]:
    """Build one controller in this process: ``{"build_s", "peak_rss_mb", "base_rss_mb"}``."""
    from sumo_lc.control.config import MpcConfig  # the child's imports, measured apart
    from sumo_lc.control.mpc import MpcController
    from sumo_lc.vehicle.params import VehicleParams

    config = MpcConfig(prediction_horizon=np_, control_horizon=nc)
    base = _rss_mb()
    t0 = time.perf_counter()
    MpcController(config, VehicleParams(), cache=False)
    build_s = time.perf_counter() - t0
    return {"build_s": build_s, "peak_rss_mb": _rss_mb() - base, "base_rss_mb": base}


def measure(np_: int, nc: int, timeout_s: float, max_memory_gb: float) -> dict[str, object]:
    """:func:`build_once` in a child process with a time and an address-space limit."""
    limit = int(max_memory_gb * 2**30)

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    cmd = [sys.executable, __file__, "--one", str(np_), str(nc)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                              preexec_fn=cap, check=False)
    except subprocess.TimeoutExpired:
        return {"np": np_, "nc": nc, "status": f"> {timeout_s:g} s"}
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["?"])[-1]
        status = "out of memory" if "memory" in tail.lower() or "alloc" in tail.lower() else tail
        return {"np": np_, "nc": nc, "status": status[:60]}
    return {"np": np_, "nc": nc, "status": "ok", **json.loads(done.stdout.splitlines()[-1])}


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(t) for t in text.split(",") if t.strip())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--np", type=_ints, default=DEFAULT_NP, help="prediction horizons")
    parser.add_argument("--nc", type=_ints, default=DEFAULT_NC, help="control horizons")
    parser.add_argument("--timeout", type=float, default=120.0, help="per build [s]")
    parser.add_argument("--max-memory-gb", type=float, default=4.0, help="per build [GB]")
    parser.add_argument("--one", type=int, nargs=2, metavar=("NP", "NC"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(build_once(*args.one)))
        return 0
    load_before = load_average()
    rows = []
    for np_ in args.np:
        for nc in args.nc:
            if nc > np_:
                continue
            r = measure(np_, nc, args.timeout, args.max_memory_gb)
            if r["status"] == "ok":
                rows.append([np_, nc, f"{r['build_s']:.2f}", f"{r['peak_rss_mb']:.0f}"])
            else:
                rows.append([np_, nc, r["status"], "-"])
            print(f"Np {np_}, Nc {nc}: {r['status']}", file=sys.stderr, flush=True)
    write_table("mpc_build", ("Np", "Nc", "build [s]", "peak RSS of the build [MB]"), rows,
                notes=f"Load average before: {load_before}. {options_note(parser, args)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
