"""CasADi Functions compiled to C and loaded back, cached on disk by their generated code.

The node functions of a collocation NLP (:mod:`ocp.hessian`) are small and evaluated on every
node at every iteration; CasADi's virtual machine runs them ~10x slower than the same code
compiled (sprint on/off node Hessian, 30,869 instructions: 27 ms against 2.4 ms on 180 nodes,
gcc -O1 in 4 s).  A Function whose C code is the same (the same model in another phase, another
solve, another process) is compiled once: the cache key is a hash of the code.

``CYCLINGOCP_COMPILE_CACHE`` names the cache folder (default ``~/.cache/cyclingocp/compiled``);
``CYCLINGOCP_COMPILE=0`` switches compilation off (the Functions are then evaluated as they are);
``CYCLINGOCP_COMPILE_CACHE_MB`` caps the folder's size (default 500 MB; a test run adds ~5 MB, and
every change of a model or of CasADi adds its own libraries): after each compilation the libraries
used longest ago go first.
"""
from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca

COMPILER = os.environ.get("CC", "gcc")
# -O1: 4 s for the sprint node Hessian and Jacobian, as fast to evaluate as -O2 (12 s)
FLAGS = ("-O1", "-fPIC", "-shared")
_loaded: dict[str, ca.Function] = {}
_of_function: dict[int, tuple] = {}  # id(f) -> (f, compiled f)
KEPT = 64  # entries of the in-process caches keyed by Function objects (oldest dropped first)


def remember(cache: dict, key, value, kept=None):
    """``cache[key] = value``, dropping the oldest entries beyond ``kept`` (default ``KEPT``; a
    long session meets many models, and the entries hold Functions alive)."""
    cache[key] = value
    while len(cache) > (KEPT if kept is None else kept):
        cache.pop(next(iter(cache)))
    return value
stats = {"compiled": 0, "loaded_from_disk": 0, "reused": 0, "failed": 0}


def cache_limit_bytes() -> int:
    return int(float(os.environ.get("CYCLINGOCP_COMPILE_CACHE_MB", "500")) * 2 ** 20)


def prune(folder: Path, limit_bytes: int, keep: Path | None = None) -> list[str]:
    """Delete the libraries of ``folder`` used longest ago (by modification time, which a load
    refreshes) until the rest fit in ``limit_bytes``; ``keep`` (the library just compiled) and a
    library whose key another process holds (compiling or loading it) are skipped.  Returns the
    names deleted.  (A process that has loaded a deleted library keeps it; one that looks for it
    again compiles it again.)"""
    libs = []
    for lib in folder.glob("*.so"):
        try:
            st = lib.stat()
        except FileNotFoundError:
            continue
        libs.append((st.st_mtime, st.st_size, lib))
    total = sum(size for _, size, _ in libs)
    deleted = []
    for _, size, lib in sorted(libs, key=lambda x: x[0]):
        if total <= limit_bytes:
            break
        if keep is not None and lib.name == keep.name:
            continue
        lock_path = folder / f"{lib.stem.rsplit('_', 1)[-1]}.lock"
        with open(lock_path, "a") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                continue
            lib.unlink(missing_ok=True)
            lock_path.unlink(missing_ok=True)
        total -= size
        deleted.append(lib.name)
    return deleted


def cache_folder() -> Path:
    return Path(os.environ.get("CYCLINGOCP_COMPILE_CACHE", Path.home() / ".cache" / "cyclingocp" / "compiled"))


def enabled() -> bool:
    return os.environ.get("CYCLINGOCP_COMPILE", "1") != "0" and shutil.which(COMPILER) is not None


def compiled_source(f: ca.Function) -> str:
    """The C code CasADi generates for ``f``."""
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("f.c", {"with_header": False})
        cg.add(f)
        cg.generate(tmp + os.sep)
        return Path(tmp, "f.c").read_text()


def compiled(f: ca.Function) -> ca.Function:
    """``f`` as compiled C (same inputs, outputs and values), or ``f`` itself where compilation is
    off or fails (with a warning naming the compiler's message)."""
    if not enabled():
        return f
    known = _of_function.get(id(f))
    if known is not None and known[0] is f:  # the same Function object (phases share theirs): no code generation
        stats["reused"] += 1
        return known[1]
    out = _compiled(f)
    remember(_of_function, id(f), (f, out))  # f kept alive while remembered, so its id is not reused
    return out


def _compiled(f: ca.Function) -> ca.Function:
    src = compiled_source(f)
    key = hashlib.sha256((" ".join((COMPILER,) + FLAGS) + "\n" + ca.__version__ + "\n" + src).encode()).hexdigest()[:24]
    if key in _loaded:
        stats["reused"] += 1
        return _loaded[key]
    folder = cache_folder()
    lib = folder / f"{f.name()}_{key}.so"
    new_library = False
    try:
        folder.mkdir(parents=True, exist_ok=True)
        # one process compiles a key, the others wait for it (sweep workers building the same model)
        with open(folder / f"{key}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if lib.exists():
                stats["loaded_from_disk"] += 1
                os.utime(lib)  # used now: the last to be pruned
            else:
                with tempfile.TemporaryDirectory(dir=folder) as tmp:
                    c_file, so_file = Path(tmp, "f.c"), Path(tmp, "f.so")
                    c_file.write_text(src)
                    run = subprocess.run([COMPILER, *FLAGS, str(c_file), "-o", str(so_file), "-lm"],
                                         capture_output=True, text=True)
                    if run.returncode != 0:
                        raise RuntimeError(f"exit status {run.returncode}: {run.stderr.strip()[-2000:]}")
                    os.replace(so_file, lib)  # atomic: a reader never sees half a library
                stats["compiled"] += 1
                new_library = True
        out = ca.external(f.name(), str(lib))
        if new_library:  # (outside this key's lock, which prune would find held; after loading it)
            prune(folder, cache_limit_bytes(), keep=lib)
    except Exception as err:  # noqa: BLE001 - any failure falls back to the interpreted Function
        stats["failed"] += 1
        warnings.warn(f"compiling CasADi function '{f.name()}' with {COMPILER} failed ({err}); it is evaluated "
                      f"uncompiled (slower, same values). Set CYCLINGOCP_COMPILE=0 to skip compiling.")
        return f
    _loaded[key] = out
    return out
