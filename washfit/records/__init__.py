"""Typed records: the data schema and scene registry, the output files' records, open_results, the data dictionary."""
