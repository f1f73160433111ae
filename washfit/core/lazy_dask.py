"""xarray without dask's import cost where no dask object can exist yet.

xarray imports ``dask.array`` when it builds its first Variable (to ask whether the data is a
masked dask array), ``dask.base`` when it asks whether an object is a dask collection, and
``dask.distributed`` on every ``to_netcdf`` (to choose a lock for dask's scheduler). With dask
installed (washfit's ``[dask]`` extra) that was 0.2-0.5 s of a fast-tier campaign that never
makes a dask object, whose floor is reading its files.

:func:`install` answers those three questions without importing dask while the module that
could make such an object is not imported: no object can be a dask array before ``dask.array``
is, nor a dask collection before ``dask`` is, and no scheduler is active before ``dask`` is. Once
dask is imported (the dask executor, a user's own dask arrays) xarray's own answers are used, so
nothing changes then. Each patch is applied only where xarray has the function or cache it
replaces (checked at install), so a change inside xarray leaves xarray as it is, only slower.
"""

from __future__ import annotations

import sys

__all__ = ["install"]

_MARK = "_washfit_lazy_dask"


class _LazyDaskModule:
    """xarray's record of the dask duck-array module, resolved once dask.array is imported."""

    def __init__(self, factory):
        self._factory = factory
        self._real = None

    def _resolve(self):
        if self._real is None:
            self._real = self._factory("dask")
        return self._real

    @property
    def type(self):
        # Before dask.array is imported no object can be a dask array: isinstance(x, ()) is False.
        if self._real is None and "dask.array" not in sys.modules:
            return ()
        return self._resolve().type

    def __getattr__(self, name):  # module, version, available: xarray's own answer
        return getattr(self._resolve(), name)


def _lazy_scheduler(real):
    def get_dask_scheduler(get=None, collection=None):
        # No dask scheduler is active before dask is imported; None picks the same (threaded)
        # lock and no autoclose, as xarray's "threaded" answer does when nothing is chunked.
        if get is None and collection is None and "dask" not in sys.modules:
            return None
        return real(get, collection)

    setattr(get_dask_scheduler, _MARK, True)
    return get_dask_scheduler


def _lazy_collection(real):
    def is_dask_collection(x):
        return "dask" in sys.modules and real(x)

    setattr(is_dask_collection, _MARK, True)
    return is_dask_collection


def _patch(module, name, wrap):
    real = getattr(module, name, None)
    if callable(real) and not getattr(real, _MARK, False):
        setattr(module, name, wrap(real))


def install():
    """Make xarray skip dask's import until dask is imported (idempotent).

    Returns
    -------
    bool
        Whether xarray's duck-array cache took the lazy record (False: dask was already
        resolved, or this xarray keeps no such cache).

    Raises
    ------
    ImportError
        When xarray is not installed.
    """
    from xarray.backends import locks, writers
    from xarray.namedarray import pycompat, utils

    for module in (locks, writers):
        _patch(module, "get_dask_scheduler", _lazy_scheduler)
    _patch(utils, "is_dask_collection", _lazy_collection)
    cache = getattr(pycompat, "_cached_duck_array_modules", None)
    factory = getattr(pycompat, "DuckArrayModule", None)
    if not isinstance(cache, dict) or factory is None or "dask" in cache:
        return False
    cache["dask"] = _LazyDaskModule(factory)
    return True
