"""Typed records: data schema, scene registry, output records, open_results, data dictionary."""
