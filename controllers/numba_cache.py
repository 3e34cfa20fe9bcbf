"""Numba's on-disk cache, kept honest about code compiled in from other modules.

Numba keys a cached function on its own source file only, yet the machine code of the functions
it calls from other modules (and their constants) is built into it. An edit to
:mod:`uuvsim.plant.hydrodynamics` would leave the plant's cached kernels flying the old physics.
:func:`drop_stale` deletes a module's cached kernels when one of the files they compile in has
changed since they were cached.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def drop_stale(dispatcher, module_file: str, dependencies: list[str]) -> None:
    """Delete the cache of ``module_file``'s kernels if a file in ``dependencies`` changed.

    Parameters
    ----------
    dispatcher : numba dispatcher
        Any ``@njit(cache=True)`` function of the module (it tells where its cache is).
    module_file : str
        ``__file__`` of the module whose kernels are cached.
    dependencies : list of str
        Source files whose compiled code the module's kernels take in.

    Notes
    -----
    Call it at import, before any kernel runs. A cache that cannot be read or written is left
    alone: Numba then compiles in memory, which is slower but never stale.
    """
    try:
        folder = Path(dispatcher._cache.cache_path)
    except AttributeError:  # a Numba without this cache layout: nothing to keep honest
        return
    stem = Path(module_file).stem
    digest = hashlib.sha256()
    for source in dependencies:
        digest.update(Path(source).read_bytes())
    marker = folder / f"{stem}.dependencies"
    try:
        if marker.read_text() == digest.hexdigest():
            return
    except OSError:
        pass
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for cached in folder.glob(f"{stem}.*.nb[ic]"):
            cached.unlink(missing_ok=True)
        marker.write_text(digest.hexdigest())
    except OSError:
        pass
