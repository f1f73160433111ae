"""washfit: analysis pipeline for washboard-road plow experiments.

The pipeline's stages, one module each::

    io/         read the rig's raw runs (TDMS, CSV + JSON, netCDF) into canonical datasets
    schema      the data schema (``data_schema/``) and its validator
    simulate/   forward simulator of the four scenes, with known truth
    tiers       the analysis tier resolved once into its routes (lockin, laws)
    clock       a run's timing (RunClock) shared by its demodulations
    lockin      complex amplitudes at the excitation frequency (fast / accurate tiers)
    transfer    per-run transfer functions H, G and the imprint ratio chi
    models      lmfit models of H(omega) and G(omega)
    laws        fits of the lift-force laws across a campaign (B0, C0, v0, chi, mu, rho)
    stability   growth rate sigma(k), critical velocity v_c, fastest mode k*
    freeplow    growth rates and emerging wavelengths from free-plow runs
    design      which runs to do next: c/D-optimal choice over a feasible grid
    campaign    ``washfit analyze``: batch analysis, caching, executors
    report/     HTML and PDF reports with the paper's figures
    bench       speed against accuracy, measured
    results     typed records of the output files; results_xarray: ``open_results(OUT_DIR)``
    datadict    the data dictionary: unit and meaning of every output column and key

``washfit.open_results(OUT_DIR)`` opens an output folder: ``.runs`` an xarray Dataset indexed by
run_id with units and long names, ``.constants``, ``.stability``, ``.summary`` records.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "open_results"]


def __getattr__(name):
    # open_results imports xarray and pandas: only when asked for, not on `import washfit`.
    if name == "open_results":
        from washfit.results_xarray import open_results

        return open_results
    raise AttributeError(f"module 'washfit' has no attribute {name!r}")
