"""Shared foundations: errors, input checks, atomic writes, the glossary, tiers, QC flags, docs.

The glossary holds the paper's symbols; :mod:`washfit.core.docs` the docstring entries many
functions share; :mod:`washfit.core.lazy_dask` the optional dask arrays.
"""
