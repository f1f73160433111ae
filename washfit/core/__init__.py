"""Shared foundations: errors, input checks, atomic writes, the glossary of the paper's symbols, tiers, QC flags, lazy dask."""
