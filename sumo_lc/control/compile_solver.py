"""``python -m sumo_lc.control.compile_solver SETTINGS_JSON``: compile one MPC's QP data into
the solver cache, detached from the process that asked (see
:func:`sumo_lc.control.mpc.compile_in_background`). Prints nothing; exits 0 when the library
is in the cache, 1 otherwise (the cache records why)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import load_qp_step
from sumo_lc.control.solver_cache import CompileWhen, SolverCache
from sumo_lc.vehicle.params import VehicleParams


def main(argv: list[str] | None = None) -> int:
    settings = json.loads((sys.argv[1:] if argv is None else argv)[0])
    cache = SolverCache(Path(settings["folder"]), codegen=True, compiler=settings["compiler"],
                        compile_flags=tuple(settings["flags"]),
                        compile_timeout_s=settings["timeout_s"], compile_when=CompileWhen.NOW)
    _, source = load_qp_step(MpcConfig(**settings["config"]),
                             VehicleParams(**settings["vehicle"]), cache)
    return 0 if source.compiled else 1


if __name__ == "__main__":
    raise SystemExit(main())
