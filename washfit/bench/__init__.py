"""Benchmarks a user runs on their own machine to choose a tier (``washfit bench NAME``).

Speed against accuracy of the tiers (``tiers``, ``lockin``), and the speed of the campaign
analysis, the report stage, the simulator, the stability maps and the profile scans. One module
per benchmark in this package; each defines ``register(subparsers)`` adding its own subcommand
under ``washfit bench``. A module that does not exist yet is skipped.

The project's validation studies (coverage of random effects, free growth, ladders, the design;
the scale sweep) are not here: they live in ``benchmarks/`` at the repository's root.
"""

BENCHES = [
    "lockin",
    "simulate",
    "stability",
    "campaign",
    "tiers",
    "profiles",
    "report",
]
