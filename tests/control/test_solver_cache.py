"""The MPC's on-disk solver cache: keys, warm loads, damaged entries, concurrent writers.

Every test works in its own ``tmp_path`` (``SUMO_LC_CACHE_DIR`` is set for the whole module,
so no test touches ``~/.cache``) and uses a short-horizon controller: a build takes about
0.1 s, a C compilation about 1 s.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import shutil
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from sumo_lc.cli.main import main
from sumo_lc.control.config import MpcConfig
from sumo_lc.control.mpc import (
    QP_STEP_NAME,
    MpcController,
    SolveStatus,
    data_key,
    library_entry_name,
    load_qp_step,
    solver_key,
)
from sumo_lc.control.solver_cache import (
    CACHE_DIR_ENV,
    CODEGEN_ENV,
    SolverCache,
    SolverKey,
    cache_info,
    clear_cache,
    default_cache_dir,
)
from sumo_lc.control.tracking import initial_state_on, track
from sumo_lc.planning.quintic import quintic_lane_change
from sumo_lc.planning.trajectory import Trajectory
from sumo_lc.vehicle.params import VehicleParams, VehicleState

VEHICLE = VehicleParams()
SMALL = MpcConfig(prediction_horizon=4, control_horizon=1)
"""A controller that builds in about 0.1 s (the default one takes about 1 s)."""


@pytest.fixture(autouse=True)
def cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Every test's default cache folder: ``tmp_path/cache/mpc``."""
    monkeypatch.setenv(CACHE_DIR_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(CODEGEN_ENV, raising=False)
    return tmp_path / "cache" / "mpc"


@pytest.fixture(scope="module")
def reference() -> Trajectory:
    return quintic_lane_change(20.0, 4.0)


def off_reference(reference: Trajectory) -> VehicleState:
    return dataclasses.replace(initial_state_on(reference), y_m=0.3, yaw_rad=0.01)


def commands(ctrl: MpcController, reference: Trajectory, steps: int = 15) -> list[tuple]:
    """(steering, accel, status) of ``steps`` steps from a state off the reference."""
    state = off_reference(reference)
    ctrl.reset()
    outs = [ctrl.step(state, reference, 0.02 * k) for k in range(steps)]
    return [(o.steering_rad, o.accel_mps2, o.status) for o in outs]


def entries(folder: Path, suffix: str) -> list[Path]:
    return sorted(folder.glob(f"*{suffix}"))


# --------------------------------------------------------------------------- the cache folder


def test_cache_folder_environment_variables(tmp_path: Path, cache_dir: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    assert default_cache_dir() == cache_dir
    env = {"XDG_CACHE_HOME": str(tmp_path / "xdg")}
    assert default_cache_dir(env) == tmp_path / "xdg" / "sumo-lc" / "mpc"
    assert default_cache_dir({"XDG_CACHE_HOME": "relative"}) == (
        Path.home() / ".cache" / "sumo-lc" / "mpc"
    )
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir({}) == tmp_path / "home" / ".cache" / "sumo-lc" / "mpc"
    assert SolverCache.from_environment({CODEGEN_ENV: "0"}).codegen is False
    assert SolverCache.from_environment({CODEGEN_ENV: "1"}).codegen is True
    assert SolverCache.from_environment({}).folder == default_cache_dir({})


def test_the_default_controller_uses_the_folder_of_the_variable(cache_dir: Path,
                                                                monkeypatch: pytest.MonkeyPatch,
                                                                reference: Trajectory) -> None:
    monkeypatch.setenv(CODEGEN_ENV, "0")
    cold = MpcController(SMALL, VEHICLE)
    assert not cold.solver_source.cached and not cold.solver_source.compiled
    assert len(entries(cache_dir, ".casadi")) == 1
    warm = MpcController(SMALL, VEHICLE)
    assert warm.solver_source.cached
    assert commands(warm, reference) == commands(cold, reference)


# --------------------------------------------------------------------------- keys


def test_a_changed_setting_is_a_different_key() -> None:
    key = solver_key(SMALL, VEHICLE)
    assert solver_key(MpcConfig(prediction_horizon=4, control_horizon=1), VehicleParams()) == key
    changed = [
        solver_key(dataclasses.replace(SMALL, weight_lateral=101.0), VEHICLE),
        solver_key(dataclasses.replace(SMALL, qp_solver="qrqp"), VEHICLE),
        solver_key(dataclasses.replace(SMALL, model_actuator_lag=False), VEHICLE),
        solver_key(SMALL, dataclasses.replace(VEHICLE, mass=VEHICLE.mass * (1 + 1e-15))),
        solver_key(SMALL, dataclasses.replace(VEHICLE, accel_time_constant=0.3)),
    ]
    digests = {k.digest for k in changed}
    assert key.digest not in digests and len(digests) == len(changed)
    name = key.file_name(QP_STEP_NAME, ".casadi")
    assert name.startswith(QP_STEP_NAME + "-") and name.endswith(".casadi")
    assert key.extended(machine="x").digest != key.digest


def test_the_qp_solvers_share_the_compiled_data() -> None:
    """The QP data do not depend on the QP solver: one C source and library for all."""
    qrqp = dataclasses.replace(SMALL, qp_solver="qrqp")
    assert data_key(qrqp, VEHICLE) == data_key(SMALL, VEHICLE)
    assert solver_key(qrqp, VEHICLE) != solver_key(SMALL, VEHICLE)
    assert data_key(dataclasses.replace(SMALL, max_jerk=9.0), VEHICLE) != data_key(SMALL, VEHICLE)


def test_the_key_names_the_versions_and_the_source() -> None:
    text = solver_key(SMALL, VEHICLE).text
    for part in ('"casadi"', '"sumo_lc"', '"sources"', '"weight_lateral"', '"mass"'):
        assert part in text


# --------------------------------------------------------------------------- cold and warm


def test_cold_then_warm_give_the_same_commands(tmp_path: Path, reference: Trajectory) -> None:
    cache = SolverCache(tmp_path / "c", codegen=False)
    plain = MpcController(SMALL, VEHICLE, cache=False)
    cold = MpcController(SMALL, VEHICLE, cache=cache)
    warm = MpcController(SMALL, VEHICLE, cache=cache)
    assert not plain.solver_source.cached and not cold.solver_source.cached
    assert warm.solver_source.cached and not warm.solver_source.compiled
    expected = commands(plain, reference)
    assert expected[0][2] is SolveStatus.OK
    assert commands(cold, reference) == expected
    assert commands(warm, reference) == expected
    assert not (tmp_path / "cache").exists()  # cache=False and an explicit cache: no default


def test_compiled_cold_then_warm_give_the_same_commands(tmp_path: Path,
                                                         reference: Trajectory) -> None:
    cache = SolverCache(tmp_path / "c")
    cold = MpcController(SMALL, VEHICLE, cache=cache)
    if not cold.solver_source.compiled:
        pytest.skip("no working C compiler")
    warm = MpcController(SMALL, VEHICLE, cache=cache)
    assert warm.solver_source.compiled and warm.solver_source.cached
    assert len(entries(cache.folder, ".c")) == 1 and len(entries(cache.folder, ".so")) == 1
    expected = commands(MpcController(SMALL, VEHICLE, cache=False), reference)
    assert commands(cold, reference) == expected
    assert commands(warm, reference) == expected
    # two controllers on one library, stepped in turn: independent (no shared buffers)
    other = MpcController(SMALL, VEHICLE, cache=cache)
    state = off_reference(reference)
    warm.reset()
    mixed = []
    for k in range(15):
        out = warm.step(state, reference, 0.02 * k)
        other.step(dataclasses.replace(state, y_m=-1.0), reference, 1.0 + 0.02 * k)
        mixed.append((out.steering_rad, out.accel_mps2, out.status))
    assert mixed == expected
    # another QP solver reuses the compiled QP data
    qrqp = dataclasses.replace(SMALL, qp_solver="qrqp")
    shared = MpcController(qrqp, VEHICLE, cache=cache)
    assert shared.solver_source.compiled and shared.solver_source.cached
    assert commands(shared, reference) == commands(MpcController(qrqp, VEHICLE, cache=False),
                                                   reference)
    # a whole closed loop, bit for bit (solve times aside)
    a = track(reference, VEHICLE, SMALL, mpc=warm).timeseries.drop(columns="solve_time_s")
    b = track(reference, VEHICLE, SMALL, mpc=MpcController(SMALL, VEHICLE, cache=False))
    assert a.equals(b.timeseries.drop(columns="solve_time_s"))


def test_a_missing_compiler_warns_and_falls_back(tmp_path: Path, reference: Trajectory) -> None:
    cache = SolverCache(tmp_path / "c", compiler="no-such-compiler-sumo-lc")
    with pytest.warns(RuntimeWarning, match="not found"):
        ctrl = MpcController(SMALL, VEHICLE, cache=cache)
    assert not ctrl.solver_source.compiled
    assert len(entries(cache.folder, ".c")) == 1  # the C source is kept for later
    assert commands(ctrl, reference) == commands(MpcController(SMALL, VEHICLE, cache=False),
                                                 reference)


def test_a_failing_compiler_warns_falls_back_and_is_not_retried(tmp_path: Path) -> None:
    cache = SolverCache(tmp_path / "c", compiler="false")  # exits 1
    with pytest.warns(RuntimeWarning, match="failed"):
        _, source = load_qp_step(SMALL, VEHICLE, cache)
    assert not source.compiled
    assert entries(cache.folder, ".so") == []
    assert len(entries(cache.folder, ".failed")) == 1
    with pytest.warns(RuntimeWarning, match="failed before"):
        _, source = load_qp_step(SMALL, VEHICLE, cache)
    assert source.cached and not source.compiled  # the serialized function, no compiler run
    assert cache.clear() > 0 and cache.info().entries == 0


def test_a_compile_in_progress_elsewhere_is_not_waited_for(tmp_path: Path) -> None:
    """Another process holds the library's lock: no compile (the missing compiler would
    warn), no waiting, the SX function instead."""
    cache = SolverCache(tmp_path / "c", compiler="no-such-compiler-sumo-lc")
    name = library_entry_name(cache, data_key(SMALL, VEHICLE))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with cache.exclusive(name) as mine:
            assert mine
            _, source = load_qp_step(SMALL, VEHICLE, cache)
    assert not source.compiled
    assert entries(cache.folder, ".casadi") and not entries(cache.folder, ".so")


def test_a_lock_is_exclusive(tmp_path: Path) -> None:
    cache = SolverCache(tmp_path / "c")
    with cache.exclusive("x") as first:
        with cache.exclusive("x") as second:
            assert first and not second
        with cache.exclusive("y") as other:
            assert other
    with cache.exclusive("x") as again:
        assert again


# --------------------------------------------------------------------------- damage


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "flipped"])
def test_a_damaged_serialized_entry_is_rebuilt(tmp_path: Path, reference: Trajectory,
                                                damage: str) -> None:
    cache = SolverCache(tmp_path / "c", codegen=False)
    expected = commands(MpcController(SMALL, VEHICLE, cache=cache), reference)
    (path,) = entries(cache.folder, ".casadi")
    data = path.read_bytes()
    damaged = {
        "garbage": b"not a casadi function",
        "truncated": data[: len(data) // 2],
        "empty": b"",
        "flipped": data[:100] + bytes([data[100] ^ 1]) + data[101:],
    }[damage]
    path.write_bytes(damaged)
    assert cache.read(path.name) is None
    ctrl = MpcController(SMALL, VEHICLE, cache=cache)
    assert not ctrl.solver_source.cached  # rebuilt...
    assert cache.read(path.name) is not None  # ...and stored again
    assert commands(ctrl, reference) == expected
    assert MpcController(SMALL, VEHICLE, cache=cache).solver_source.cached


def test_a_valid_entry_of_the_wrong_shape_is_rebuilt(tmp_path: Path) -> None:
    cache = SolverCache(tmp_path / "c", codegen=False)
    load_qp_step(SMALL, VEHICLE, cache)
    other = dataclasses.replace(SMALL, prediction_horizon=5)
    load_qp_step(other, VEHICLE, cache)
    mine = solver_key(SMALL, VEHICLE).file_name(QP_STEP_NAME, ".casadi")
    theirs = solver_key(other, VEHICLE).file_name(QP_STEP_NAME, ".casadi")
    cache.write(mine, cache.read(theirs) or b"")
    _, source = load_qp_step(SMALL, VEHICLE, cache)
    assert not source.cached


def test_an_entry_of_the_single_output_step_function_is_rebuilt(tmp_path: Path) -> None:
    """A step function without the KKT output (as cached before it had one), stored under
    today's name, is never loaded: the source digest names it apart, and were it not, the
    signature check rebuilds it."""
    cache = SolverCache(tmp_path / "c", codegen=False)
    step, _ = load_qp_step(SMALL, VEHICLE, cache)
    assert step.n_out() == 2
    args = [ca.MX.sym(f"a{k}", step.sparsity_in(k)) for k in range(step.n_in())]
    old = ca.Function(QP_STEP_NAME, args, [step(*args)[0]])
    cache.write(solver_key(SMALL, VEHICLE).file_name(QP_STEP_NAME, ".casadi"),
                old.serialize().encode("ascii"))
    step, source = load_qp_step(SMALL, VEHICLE, cache)
    assert not source.cached and step.n_out() == 2
    assert load_qp_step(SMALL, VEHICLE, cache)[1].cached


def test_a_damaged_library_is_rebuilt(tmp_path: Path, reference: Trajectory) -> None:
    cache = SolverCache(tmp_path / "c")
    if not MpcController(SMALL, VEHICLE, cache=cache).solver_source.compiled:
        pytest.skip("no working C compiler")
    (lib,) = entries(cache.folder, ".so")
    lib.write_bytes(lib.read_bytes()[:4096])  # an ELF header, then nothing
    ctrl = MpcController(SMALL, VEHICLE, cache=cache)
    assert ctrl.solver_source.compiled and not ctrl.solver_source.cached
    assert cache.verified_path(lib.name) is not None
    expected = commands(MpcController(SMALL, VEHICLE, cache=False), reference)
    assert commands(ctrl, reference) == expected


def test_an_unwritable_folder_means_no_cache(tmp_path: Path, reference: Trajectory) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache folder's parent should be")
    cache = SolverCache(blocker / "mpc")
    with pytest.warns(RuntimeWarning, match="cannot write"):
        ctrl = MpcController(SMALL, VEHICLE, cache=cache)
    assert not ctrl.solver_source.cached and not ctrl.solver_source.compiled
    assert commands(ctrl, reference)[0][2] is SolveStatus.OK
    assert cache.info().entries == 0 and cache.clear() == 0


# --------------------------------------------------------------------------- concurrency


def _write_many(folder: str, name: str, fill: int, times: int) -> None:
    cache = SolverCache(Path(folder))
    payload = bytes([fill]) * 2_000_000
    for _ in range(times):
        assert cache.write(name, payload) is not None


def test_concurrent_writers_of_one_entry_never_corrupt_it(tmp_path: Path) -> None:
    """Two processes rewrite one entry (2 MB, different contents) while this one reads it:
    every read is complete (one writer's bytes), never a mix or a truncated file."""
    folder = tmp_path / "c"
    ctx = multiprocessing.get_context("fork")
    writers = [ctx.Process(target=_write_many, args=(str(folder), "e.casadi", fill, 15))
               for fill in (1, 2)]
    for w in writers:
        w.start()
    cache = SolverCache(folder)
    seen = set()
    while any(w.is_alive() for w in writers):
        data = cache.read("e.casadi")
        if data is not None:
            assert len(data) == 2_000_000 and data.count(data[:1]) == len(data)
            seen.add(data[0])
    for w in writers:
        w.join()
        assert w.exitcode == 0
    assert cache.read("e.casadi") is not None and seen <= {1, 2}
    assert sorted(p.name for p in folder.iterdir()) == ["e.casadi"]  # no temporary left


def _build_small(folder: str) -> bool:
    cache = SolverCache(Path(folder), codegen=False)
    return MpcController(SMALL, VEHICLE, cache=cache).solver_source.cached


def test_two_processes_building_one_controller_at_once(tmp_path: Path,
                                                       reference: Trajectory) -> None:
    folder = tmp_path / "c"
    with multiprocessing.get_context("fork").Pool(2) as pool:
        pool.map(_build_small, [str(folder)] * 2)
    cache = SolverCache(folder, codegen=False)
    warm = MpcController(SMALL, VEHICLE, cache=cache)
    assert warm.solver_source.cached
    assert commands(warm, reference) == commands(MpcController(SMALL, VEHICLE, cache=False),
                                                 reference)


# --------------------------------------------------------------------------- info, clear, CLI


def test_info_and_clear(cache_dir: Path) -> None:
    assert cache_info().entries == 0 and cache_info().folder == cache_dir
    cache = SolverCache(cache_dir)
    cache.write("a.casadi", b"x" * 10)
    cache.write("b.c", b"int x;")
    (cache_dir / "unrelated.txt").write_text("not ours")
    with cache.exclusive("b.so") as mine:
        assert mine and (cache_dir / "b.so.lock").exists()
        (cache_dir / "c.so.lock").write_text("")  # another process's, held or left behind
    assert not (cache_dir / "b.so.lock").exists()  # the holder removes its lock file
    info = cache_info()
    assert info.entries == 2 and info.bytes > 16
    assert clear_cache() == 3  # two entries and the other lock file
    assert cache_info().entries == 0
    assert (cache_dir / "unrelated.txt").exists()


def _cli(*argv: str) -> int:
    return main(list(argv))  # the real entry point


def test_cli_info_and_clear(cache_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _cli("cache", "info") == 0
    assert "does not exist yet" in capsys.readouterr().out
    SolverCache(cache_dir).write("a.casadi", b"x" * 2048)
    assert _cli("cache", "info") == 0
    out = capsys.readouterr().out
    assert str(cache_dir) in out and "1 entry," in out and "KiB" in out
    assert _cli("cache", "clear") == 0
    assert "removed 1 file " in capsys.readouterr().out
    assert not any(cache_dir.iterdir())


def test_trailer_detects_every_kind_of_damage(tmp_path: Path) -> None:
    cache = SolverCache(tmp_path / "c")
    payload = np.arange(1000, dtype=float).tobytes()
    path = cache.write("p.casadi", payload)
    assert path is not None and cache.read("p.casadi") == payload
    raw = path.read_bytes()
    for bad in (raw[:-1], raw + b"x", raw[1:], b"\x00" * len(raw)):
        path.write_bytes(bad)
        assert cache.read("p.casadi") is None
    assert cache.read("missing.casadi") is None


def test_an_entry_of_another_key_under_an_entry_name_is_refused(tmp_path: Path) -> None:
    """A compiled library (or any entry) of other settings copied under an entry's name is
    not loaded: the trailer binds the content to the name it was written as, and the name to
    its key's digest."""
    cache = SolverCache(tmp_path / "c")
    a, b = SolverKey.of({"horizon": 20}), SolverKey.of({"horizon": 30})
    name_a, name_b = a.file_name("qp_data", ".so"), b.file_name("qp_data", ".so")
    cache.write(name_b, b"library built for horizon 30")
    shutil.copy(cache.path(name_b), cache.path(name_a))
    assert cache.read(name_b) == b"library built for horizon 30"
    assert cache.read(name_a) is None and cache.verified_path(name_a) is None


def test_the_first_run_says_the_solver_compiles_in_the_background(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A process that starts the background compilation says so, once, as one line; the
    lock it held for that is gone afterwards."""
    import warnings

    from sumo_lc.cli.main import _one_line_warning
    from sumo_lc.control import mpc
    from sumo_lc.control.solver_cache import CacheNotice, CompileWhen

    started: list[object] = []
    monkeypatch.setattr(mpc, "compile_in_background",
                        lambda *args: started.append(args) or object())
    cache = SolverCache(tmp_path / "c", compile_when=CompileWhen.BACKGROUND)
    with pytest.warns(CacheNotice, match="compiling the MPC solver to C in the background") as w:
        load_qp_step(SMALL, VEHICLE, cache)
    assert len(started) == 1 and len(w) == 1
    assert not list((tmp_path / "c").glob("*.lock"))
    _one_line_warning(w[0].message, w[0].category, w[0].filename, w[0].lineno)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sumo-lc: note: compiling the MPC solver")
    with warnings.catch_warnings():
        _one_line_warning(RuntimeWarning("sumo-lc: cannot write the MPC solver cache in /x\n"
                                         "(Permission denied)"), RuntimeWarning, "f.py", 1)
    assert capsys.readouterr().err == ("sumo-lc: warning: cannot write the MPC solver cache in "
                                       "/x (Permission denied)\n")
