"""On-disk cache of built MPC solvers: build once per machine, not once per process.

Building the MPC's QP function (:mod:`sumo_lc.control.mpc`) takes about a second, compiling its
QP data to C about 15 s; both depend only on the settings and the code. This module stores
their results as files, named by a digest of everything that determines them
(:class:`SolverKey`), in :func:`default_cache_dir`:

* ``$SUMO_LC_CACHE_DIR/mpc`` if that variable is set, else ``$XDG_CACHE_HOME/sumo-lc/mpc``,
  else ``~/.cache/sumo-lc/mpc``.

Every entry is written to a temporary file in the same folder, then renamed over its name
(``os.replace``, atomic): concurrent writers of one entry (sweep workers) never leave a
partial file, the last rename wins and each content is complete. Each file ends with a
trailer (SHA-256 digest of the entry's name and content, then a magic tag);
:meth:`SolverCache.read` verifies it and treats a damaged, truncated or unreadable entry as
missing (the caller rebuilds and overwrites it). The digest covers the name, and the name the
digest of the entry's key: an entry of another key copied or renamed under a name (a compiled
library of other settings) fails the check like a damaged one, whatever it holds. A folder
that cannot be written means no caching, with one warning. The lock file of an entry
(:meth:`SolverCache.exclusive`) is removed by the process that held it.

The module knows files and bytes only (no CasADi), so that ``sumo-lc cache`` stays light; the
MPC decides what an entry holds. C compilation (:meth:`SolverCache.compile_entry`)
runs the compiler on a temporary folder; its flags keep IEEE semantics (no FMA contraction,
no fast-math, no ``-march=native``), so the compiled code gives the same numbers as CasADi's
own evaluation and the library is portable to any machine of the same architecture.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import importlib.metadata
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; concurrent compiles are then only wasteful
    fcntl = None  # type: ignore[assignment]

CACHE_DIR_ENV = "SUMO_LC_CACHE_DIR"
"""Environment variable: root folder of sumo-lc's caches (the MPC's are in ``mpc/`` below)."""
CODEGEN_ENV = "SUMO_LC_MPC_CODEGEN"
"""Environment variable: ``0`` / ``false`` / ``off`` / ``no`` disables the C compilation of
the MPC's QP data (the serialized CasADi function is still cached)."""
FORMAT_VERSION = 1
"""Bumped when the layout of the entries changes (part of every key)."""
FAILED_SUFFIX = ".failed"
ENTRY_SUFFIXES = (".casadi", ".c", ".so", FAILED_SUFFIX)
"""Suffixes of the cache's entries: serialized CasADi Function, C source, shared library, and
the record of a failed compilation."""
LOCK_SUFFIX = ".lock"
COMPILE_FLAGS = ("-O1", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
"""C compiler flags: -O1 runs as fast as -O2 / -O3 on the QP data (straight-line code) and
compiles in a quarter of the time; ``-ffp-contract=off`` keeps the results bit-identical to
CasADi's virtual machine on architectures with FMA (aarch64, or x86 with -march)."""

COMPILE_ENV = "SUMO_LC_MPC_COMPILE"
"""Environment variable: when a missing library is compiled, ``background`` (the default:
a detached process compiles it while this one uses the serialized function) or ``now`` (this
process waits, about 15 s)."""


class CompileWhen(enum.Enum):
    """When a missing compiled library is made."""

    NOW = "now"
    """In this process, before the controller is ready (about 15 s, once)."""
    BACKGROUND = "background"
    """By a detached process; this one uses the serialized function meanwhile."""


_MAGIC = b"\x00SUMOLC1"
_DIGEST_SIZE = hashlib.sha256().digest_size
_TRAILER_SIZE = _DIGEST_SIZE + len(_MAGIC)
_FALSE_WORDS = ("0", "false", "off", "no")


def default_cache_dir(environ: Mapping[str, str] | None = None) -> Path:
    """The folder of the MPC solver cache, from ``environ`` (default ``os.environ``):
    ``$SUMO_LC_CACHE_DIR/mpc``, else ``$XDG_CACHE_HOME/sumo-lc/mpc`` (an absolute
    ``XDG_CACHE_HOME`` only, per the XDG specification), else ``~/.cache/sumo-lc/mpc``."""
    env = os.environ if environ is None else environ
    root = env.get(CACHE_DIR_ENV, "")
    if root:
        return Path(root).expanduser() / "mpc"
    xdg = env.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "sumo-lc" / "mpc"


def settings_fields(settings: object) -> dict[str, str]:
    """The fields of a settings dataclass as ``{name: repr(value)}`` (``repr`` of a float is
    exact: two settings give the same text iff their values are equal), with its class name
    under ``"__class__"``."""
    if not dataclasses.is_dataclass(settings) or isinstance(settings, type):
        raise TypeError(f"expected a dataclass instance, got {type(settings).__name__}")
    fields = {f.name: repr(getattr(settings, f.name)) for f in dataclasses.fields(settings)}
    return {"__class__": type(settings).__qualname__, **fields}


def source_digest(*paths: Path) -> str:
    """SHA-256 (hex) of the names and contents of the source files ``paths``."""
    h = hashlib.sha256()
    for path in paths:
        data = Path(path).read_bytes()
        h.update(Path(path).name.encode())
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def distribution_version(name: str) -> str:
    """The installed version of the distribution ``name``, ``"unknown"`` if not installed."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def machine_tag() -> str:
    """What a compiled library depends on besides its source: platform and architecture."""
    return f"{sys.platform}-{platform.machine()}"


@dataclasses.dataclass(frozen=True)
class SolverKey:
    """Everything that determines a cache entry, as one canonical JSON text.

    ``parts`` maps names to JSON values (strings, numbers, nested mappings of them); two keys
    are equal iff their canonical texts are. :attr:`digest` names the entry's files.
    """

    text: str

    @classmethod
    def of(cls, parts: Mapping[str, object]) -> SolverKey:
        """The key of ``parts`` (plus :data:`FORMAT_VERSION`)."""
        body = {"format": FORMAT_VERSION, **parts}
        return cls(json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False))

    def extended(self, **more: object) -> SolverKey:
        """This key with more parts (e.g. the compiler and machine of a library)."""
        return SolverKey.of({**json.loads(self.text), **more})

    @property
    def digest(self) -> str:
        """SHA-256 (hex) of the canonical text."""
        return hashlib.sha256(self.text.encode()).hexdigest()

    def file_name(self, stem: str, suffix: str) -> str:
        """``<stem>-<first 32 hex digits of the digest><suffix>``."""
        return f"{stem}-{self.digest[:32]}{suffix}"


@dataclasses.dataclass(frozen=True)
class CacheInfo:
    """What the cache folder holds."""

    folder: Path
    entries: int
    """Entry files (:data:`ENTRY_SUFFIXES`)."""
    bytes: int
    """Total size of all its files (entries, locks, leftovers of interrupted writes) [B]."""


def _entry_digest(name: str, payload: bytes) -> bytes:
    return hashlib.sha256(name.encode() + b"\x00" + payload).digest()


def _with_trailer(name: str, payload: bytes) -> bytes:
    return payload + _entry_digest(name, payload) + _MAGIC


def _verified(name: str, data: bytes) -> bytes | None:
    """The payload of entry ``name``'s bytes if its trailer checks out (written as that
    entry, whole), else None."""
    if len(data) < _TRAILER_SIZE or not data.endswith(_MAGIC):
        return None
    payload, digest = data[:-_TRAILER_SIZE], data[-_TRAILER_SIZE : -len(_MAGIC)]
    return payload if _entry_digest(name, payload) == digest else None


class CacheNotice(UserWarning):
    """What the cache does that a user waits for or wonders about (not a problem): the
    command line prints it as one ``sumo-lc: note:`` line."""


def notice_background_compile(folder: Path) -> None:
    """Say, once per process that starts one, that the solver compiles in the background."""
    warnings.warn(
        f"compiling the MPC solver to C in the background (about 15 s, once per machine and "
        f"settings, into {folder}); until it is done, runs use CasADi's virtual machine "
        "(the same numbers, slower steps)", CacheNotice, stacklevel=3)


@dataclasses.dataclass(frozen=True)
class SolverCache:
    """A folder of solver entries, and how to compile C for it.

    Attributes:
        folder: where the entries live (created on first write).
        codegen: compile the QP data to C (a shared library) when the compiler works.
        compiler: C compiler executable (on ``PATH`` or a path).
        compile_flags: its flags (:data:`COMPILE_FLAGS`).
        compile_timeout_s: give up compiling after this long [s] (then no library).
    """

    folder: Path
    codegen: bool = True
    compiler: str = "gcc"
    compile_flags: tuple[str, ...] = COMPILE_FLAGS
    compile_timeout_s: float = 900.0
    compile_when: CompileWhen = CompileWhen.NOW

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None) -> SolverCache:
        """The default cache: :func:`default_cache_dir`, codegen (gcc) unless
        ``$SUMO_LC_MPC_CODEGEN`` says no."""
        env = os.environ if environ is None else environ
        codegen = env.get(CODEGEN_ENV, "1").strip().lower() not in _FALSE_WORDS
        when = env.get(COMPILE_ENV, CompileWhen.BACKGROUND.value).strip().lower()
        try:
            compile_when = CompileWhen(when)
        except ValueError:
            warnings.warn(f"{COMPILE_ENV}={when!r}: expected 'now' or 'background'; using "
                          "'background'", RuntimeWarning, stacklevel=2)
            compile_when = CompileWhen.BACKGROUND
        return cls(default_cache_dir(env), codegen=codegen, compile_when=compile_when)

    # ------------------------------------------------------------------ entries
    def path(self, name: str) -> Path:
        """The file of entry ``name``."""
        return self.folder / name

    def read(self, name: str) -> bytes | None:
        """The content of entry ``name``; None if missing, unreadable or damaged."""
        try:
            data = self.path(name).read_bytes()
        except OSError:
            return None
        return _verified(name, data)

    def verified_path(self, name: str) -> Path | None:
        """The file of entry ``name`` if it is complete and undamaged (its trailer checks
        out), else None: for entries that are used as files (a shared library keeps working
        with the trailer after its end)."""
        return self.path(name) if self.read(name) is not None else None

    def write(self, name: str, payload: bytes) -> Path | None:
        """Store ``payload`` as entry ``name`` (atomically); its path, or None (with one
        warning) if the folder is not writable."""
        tmp: str | None = None
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=f".{name}.", suffix=".tmp")
            with os.fdopen(fd, "wb") as out:
                out.write(_with_trailer(name, payload))
            os.chmod(tmp, 0o644)
            os.replace(tmp, self.path(name))
            return self.path(name)
        except OSError as err:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
            self._warn_unwritable(err)
            return None

    def writable(self) -> bool:
        """True if entries can be written (creates the folder); one warning if not."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=self.folder):
                pass
        except OSError as err:
            self._warn_unwritable(err)
            return False
        return True

    def _warn_unwritable(self, err: OSError) -> None:
        warnings.warn(
            f"sumo-lc: cannot write the MPC solver cache in {self.folder} "
            f"({err.strerror or err}); building the solver without it (set "
            f"{CACHE_DIR_ENV} to a writable folder)",
            RuntimeWarning,
            stacklevel=3,
        )

    @contextlib.contextmanager
    def exclusive(self, name: str) -> Iterator[bool]:
        """Try to hold the lock of entry ``name`` without waiting (an advisory ``flock``,
        released when the block ends or the process dies): yields True if this process holds
        it, False if another one does (or no lock file can be made)."""
        lock = self.path(name + LOCK_SUFFIX)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:
            yield False
            return
        held = False
        try:
            try:
                if fcntl is not None:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                held = True
            except OSError:
                yield False
                return
            yield True
        finally:
            if held:  # no 0-byte lock file stays behind (another process that opened it
                # meanwhile locks a removed file: at worst two compile, each atomically)
                with contextlib.suppress(OSError):
                    lock.unlink()
            os.close(fd)  # releases the lock

    # ------------------------------------------------------------------ compiling
    def compile_entry(self, c_source: bytes, name: str) -> Path | None:
        """Compile ``c_source`` into the shared library entry ``name``; its path, or None
        with one warning if the compiler is missing, fails or times out. A failure of the
        compiler itself is remembered (entry ``name + ".failed"``, holding the reason), so
        that later processes do not retry it until the cache is cleared; a missing compiler
        is not (it may be installed later)."""
        marker = name + FAILED_SUFFIX
        before = self.read(marker)
        if before is not None:
            self._warn_compile(f"compiling failed before ({before.decode(errors='replace')}); "
                               "'sumo-lc cache clear' retries")
            return None
        exe = shutil.which(self.compiler)
        if exe is None:
            self._warn_compile(f"C compiler {self.compiler!r} not found")
            return None
        library, error = self._run_compiler(exe, c_source, Path(name).stem)
        if library is None:
            self.write(marker, error.encode())
            self._warn_compile(error)
            return None
        return self.write(name, library)

    def _run_compiler(self, exe: str, c_source: bytes, stem: str) -> tuple[bytes | None, str]:
        """(library bytes, "") or (None, why not)."""
        with tempfile.TemporaryDirectory(prefix="sumo-lc-cc-") as tmp:
            src, lib = Path(tmp) / f"{stem}.c", Path(tmp) / f"{stem}.so"
            src.write_bytes(c_source)
            cmd = [exe, *self.compile_flags, "-o", str(lib), str(src), "-lm"]
            try:
                done = subprocess.run(cmd, capture_output=True, text=True,
                                      timeout=self.compile_timeout_s, check=False)
            except (OSError, subprocess.TimeoutExpired) as err:
                return None, f"{self.compiler} did not finish ({err})"
            if done.returncode != 0 or not lib.is_file():
                tail = " ".join(done.stderr.strip().splitlines()[-3:])
                return None, f"{self.compiler} failed (exit {done.returncode}: {tail})"
            return lib.read_bytes(), ""

    def _warn_compile(self, why: str) -> None:
        warnings.warn(
            f"sumo-lc: {why}; the MPC evaluates its QP data with CasADi's virtual machine "
            f"instead of compiled C (same results, slower steps; {CODEGEN_ENV}=0 silences "
            "this)",
            RuntimeWarning,
            stacklevel=4,
        )

    # ------------------------------------------------------------------ housekeeping
    def info(self) -> CacheInfo:
        """Entries and bytes in :attr:`folder` (0 and 0 if it does not exist)."""
        entries = size = 0
        for path in self._files():
            with contextlib.suppress(OSError):
                size += path.stat().st_size
                entries += path.suffix in ENTRY_SUFFIXES and not path.name.startswith(".")
        return CacheInfo(self.folder, entries, size)

    def clear(self) -> int:
        """Remove every file of the cache (entries, locks, leftovers); the number removed."""
        removed = 0
        for path in self._files():
            with contextlib.suppress(OSError):
                path.unlink()
                removed += 1
        return removed

    def _files(self) -> list[Path]:
        try:
            return sorted(p for p in self.folder.iterdir() if p.is_file() and _ours(p))
        except OSError:
            return []


def _ours(path: Path) -> bool:
    """Files the cache writes: entries, their locks, temporary files of interrupted writes."""
    name = path.name
    if name.startswith("."):
        return name.endswith(".tmp")
    return path.suffix in ENTRY_SUFFIXES or name.endswith(LOCK_SUFFIX)


def cache_info(folder: Path | None = None) -> CacheInfo:
    """What the MPC solver cache holds (default folder :func:`default_cache_dir`)."""
    return SolverCache(default_cache_dir() if folder is None else folder).info()


def clear_cache(folder: Path | None = None) -> int:
    """Empty the MPC solver cache (default folder :func:`default_cache_dir`); files removed."""
    return SolverCache(default_cache_dir() if folder is None else folder).clear()
