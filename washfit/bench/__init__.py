"""Benchmarks: speed against accuracy, measured (``washfit bench NAME``).

One module per benchmark in this package; each defines ``register(subparsers)`` adding its own
subcommand under ``washfit bench``. A module that does not exist yet is skipped.
"""

BENCHES = [
    "lockin",
    "simulate",
    "stability",
    "campaign",
    "tiers",
    "profiles",
    "design",
    "growth",
    "randeff",
    "scale",
    "report",
]
