"""Compiled programs kept between processes, loaded without tracing or lowering.

JAX's persistent compilation cache (which the CLI turns on) stores compiled programs keyed by
the lowered module, so a second process still traces and lowers every program before it finds
its entry: about a second of a second ``dynslam classify`` on a 2D log. This cache keys a
jitted function's executable by what decides it, known before tracing: the function, its
static arguments, the tree, shapes and dtypes of its inputs, this package's source, JAX's and
the backend's versions, the devices and ``XLA_FLAGS``. A hit deserialises the executable and
runs it: the same binary, so the same bits.

It is off unless a directory is set (:func:`use`: the CLI sets ``<cache>/executables`` beside
JAX's cache; ``--no-cache`` leaves it off); the library never sets it. With it off, or in a process
with several devices (whose inputs may be sharded), :func:`call` is the jitted call itself. An entry that cannot be
read (truncated, another version's) is compiled again and replaced.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import sys
from pathlib import Path
from typing import Any, Callable, Iterator

__all__ = ["use", "using", "directory", "call", "source_digest", "host_fingerprint", "window_keys"]

_STATE: dict[str, Any] = {"dir": None}
_LOADED: dict[str, Callable] = {}  # key -> executable, this process


def use(path: str | os.PathLike | None) -> None:
    """Keep executables in ``path`` (created when the first is written); None turns it off."""
    _STATE["dir"] = None if path is None else Path(path)
    _LOADED.clear()


@contextlib.contextmanager
def using(path: str | os.PathLike | None) -> Iterator[None]:
    """:func:`use` ``path`` inside the block, and what was set before after it (the CLI runs each
    command inside one: a test process that runs commands keeps the library's default, off)."""
    before = _STATE["dir"]
    use(path)
    try:
        yield
    finally:
        use(before)


def directory() -> Path | None:
    """Where executables are kept, or None (off)."""
    return _STATE["dir"]


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """SHA-256 of every ``.py`` file of this package (names and contents): any change of the
    code makes new keys."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


#: JAX settings that change what a traced program is
_CONFIG = ("jax_enable_x64", "jax_default_matmul_precision", "jax_default_prng_impl", "jax_threefry_partitionable",
           "jax_numpy_dtype_promotion", "jax_numpy_rank_promotion")


@functools.lru_cache(maxsize=1)
def host_fingerprint() -> str:
    """The machine and its CPU's features: XLA's CPU code is compiled for the host's, so a cache
    directory shared by other machines keeps an entry per kind (and the same program's rounding
    may differ between kinds)."""
    import platform

    flags = ""
    try:
        with open("/proc/cpuinfo") as fh:
            flags = next((line for line in fh if line.startswith(("flags", "Features"))), "")
    except OSError:
        pass
    return f"{platform.machine()} {platform.processor()} {hashlib.sha256(flags.encode()).hexdigest()[:16]}"


def _leaf(x) -> str:
    import jax

    return str(jax.typeof(x))  # dtype, shape and weak type: what the compiled program accepts


@functools.lru_cache(maxsize=1)
def _environment() -> str:
    """What a key shares with every other key of this process: the package's source, JAX's and
    the backend's versions, the devices, the host, ``XLA_FLAGS``, the JAX settings of
    :data:`_CONFIG` (read once: the CLI sets none of them after its first program)."""
    import jax
    import jaxlib

    devices = jax.local_devices()
    return "\n".join([
        source_digest(), jax.__version__, jaxlib.__version__, devices[0].client.platform_version,
        str([d.device_kind for d in devices]), os.environ.get("XLA_FLAGS", ""), sys.version.split()[0], host_fingerprint(),
        *(f"{name}={getattr(jax.config, name, None)}" for name in _CONFIG),
    ])


def _key(fn: Callable, args: tuple, static: dict) -> str:
    import jax

    leaves, tree = jax.tree_util.tree_flatten(args)
    parts = [getattr(fn, "__module__", ""), getattr(fn, "__qualname__", repr(fn)), repr(sorted(static.items())),
             str(tree), ";".join(_leaf(x) for x in leaves), _environment()]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


@functools.lru_cache(maxsize=1)
def _set_up_lapack() -> None:
    """LAPACK's kernels (jnp.linalg.solve in the alignments) are set up when a program using them
    is first lowered; an executable loaded before that crashes the process when it runs. JAX's
    own loader of exported programs sets them up directly (``linalg.initialize_lapack``), and so
    does this, once per process; where a JAX version lacks it, lowering one 3 x 3 solve does the
    same (the first lowering of a process: 0.3-0.4 s of a second CLI run)."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    try:
        from jax._src.lax import linalg

        linalg.initialize_lapack()
    except (ImportError, AttributeError):
        jax.jit(jnp.linalg.solve).lower(np.eye(3, dtype=np.float32), np.ones(3, np.float32))


def _load(path: Path):
    import jax
    from jax.experimental.serialize_executable import deserialize_and_load

    _set_up_lapack()
    try:
        payload, in_tree, out_tree = pickle.loads(path.read_bytes())
        return deserialize_and_load(payload, in_tree, out_tree, execution_devices=jax.local_devices()[:1])
    except Exception:  # noqa: BLE001 -- any unreadable entry is compiled again
        return None


#: A compile option at its default value (no effect on the program): compiled with it, a program
#: has keys of its own in JAX's in-memory and persistent caches (see _compile)
_OWN_KEY = {"xla_embed_ir_in_executable": False}


def _compile(fn: Callable, args: tuple, static: dict):
    """``fn`` compiled afresh for ``args``, and its entry's bytes (None if it cannot be serialised).

    Afresh, because neither executable JAX may already hold serialises whole: one that JAX's
    persistent cache gave back serialises without some of its functions (loading the entry then
    fails: "NOT_FOUND: Function broadcast_multiply_fusion not found"), and one this process's
    jitted call compiled holds XLA's CPU sort comparators, which do not serialise ("`LessThan` is
    not serializable"). So the program is compiled with :data:`_OWN_KEY`, whose keys JAX's caches
    hold only from these compiles, and these are never written to JAX's persistent cache (its
    minimum compile time set out of reach for them): the same program, compiled once more when
    it is first stored.
    """
    import jax
    from jax.experimental.serialize_executable import serialize

    lowered = fn.lower(*args, **static)
    name = "jax_persistent_cache_min_compile_time_secs"
    before = getattr(jax.config, name)
    jax.config.update(name, 1e12)
    try:
        compiled = lowered.compile(dict(_OWN_KEY))
    finally:
        jax.config.update(name, before)
    try:
        return compiled, pickle.dumps(serialize(compiled))
    except Exception:  # noqa: BLE001 -- it runs, unstored
        return compiled, None


def _store(path: Path, blob: bytes) -> None:
    # a temporary renamed onto the entry: a reader sees a whole entry or none (not the
    # outputs' all-or-nothing block, whose failure is no reason to lose a compiled program)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(blob)
        os.replace(tmp, path)
    except OSError:  # a read-only or full cache directory: the run goes on without it
        tmp.unlink(missing_ok=True)


def call(fn: Callable, *args, **static):
    """``fn(*args, **static)`` for a jitted ``fn`` whose keyword arguments are its static ones:
    through the executable cache when it is on (see the module docstring)."""
    base = directory()
    if base is None:
        return fn(*args, **static)
    import jax

    if len(jax.local_devices()) > 1:  # (inputs may be placed on several devices: jit places them)
        return fn(*args, **static)
    key = _key(fn, args, static)
    exe = _LOADED.get(key)
    if exe is None:
        path = base / f"{getattr(fn, '__name__', 'program')}-{key[:40]}.bin"
        exe = _load(path) if path.is_file() else None
        if exe is None:
            exe, blob = _compile(fn, args, static)
            if blob is not None:
                _store(path, blob)
        _LOADED[key] = exe
    return exe(*args)


@functools.lru_cache(maxsize=None)
def _split_keys():
    """The jitted split (made on first use: this module does not import JAX)."""
    import jax

    def window_keys(seed, *, n):
        return jax.random.split(jax.random.PRNGKey(seed), n)

    return jax.jit(window_keys, static_argnames=("n",))


def window_keys(seed: int, n: int):
    """(n, 2) uint32 numpy ``jax.random.split(jax.random.PRNGKey(seed), n)``: the PRNG key of each
    of n windows, as one compiled program through this cache. (Made eagerly, the seed, the split
    and each chunk's slice are programs that every process traces and lowers anew: a tenth of a
    second of a second CLI run.)"""
    import numpy as np

    return np.asarray(call(_split_keys(), np.int32(seed), n=n))
