"""washfit: analysis pipeline for washboard-road plow experiments.

One package per stage of the pipeline, listed in :data:`STAGES` from the bottom up: a package
imports only from itself and from packages listed before it (``tests/test_architecture.py``
checks it, and ``docs/architecture.md`` is drawn from the same list).

``washfit.open_results(OUT_DIR)`` opens an output folder: ``.runs`` an xarray Dataset indexed by
run_id with units and long names, ``.constants``, ``.stability``, ``.summary`` records.
"""

__version__ = "0.1.0"

__all__ = ["STAGES", "__version__", "open_results"]

#: The pipeline's stage packages, lowest first, each with its one job: a package may import only
#: itself and packages before it in this list. A new package is placed here.
STAGES = (
    ("core", "errors, input checks, atomic writes, glossary, docstring entries, tiers, QC flags"),
    ("records", "the data schema and scene registry, typed output records, the data dictionary"),
    ("stats", "random-effects pooling (meta-analysis) and the distributions it needs"),
    ("model", "the paper's model: lift-force model functions, linear stability (sigma, v_c, k*)"),
    ("io", "readers of the rig's runs (TDMS, CSV + JSON, netCDF) into canonical datasets"),
    ("simulate", "the rig's forward simulator, writing runs and their truth"),
    ("free", "free-plow scenes: growth per lap, emerging wavelength, a ladder's measured v_c"),
    ("profiles", "laser profile scans: readers, modes, series growth, their output records"),
    ("demod", "one run to one runs.csv row: clock, lock-in demodulation, H, G and chi"),
    ("laws", "runs.csv to constants.json: the lift-force laws fitted across a campaign"),
    ("design", "which runs to do next: Fisher information and c/D-optimal design"),
    ("report", "HTML and PDF reports: plotting style, figures, tables, pages"),
    ("campaign", "washfit analyze and washfit profiles: scan, cache, executors, outputs"),
    ("bench", "washfit bench: speed against accuracy of the tiers on the user's machine"),
    ("cli", "the washfit command line, one module per subcommand"),
)


def __getattr__(name):
    # open_results imports xarray and pandas: only when asked for, not on `import washfit`.
    if name == "open_results":
        from washfit.records.results_xarray import open_results

        return open_results
    raise AttributeError(f"module 'washfit' has no attribute {name!r}")
