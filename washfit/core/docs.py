"""Docstring entries written once: the parameters (and sections) many functions share.

As MNE's ``mne.utils.docs``: :data:`docdict` maps a name to a numpydoc entry, and
:func:`fill_doc` substitutes ``%(name)s`` in a function's or class's docstring with it,
indented to the docstring's own indentation. After substitution ``__doc__`` is a plain numpydoc
string (what ``help()``, Sphinx and numpydoc see). A docstring that is filled writes a literal
percent sign as ``%%``.

Use::

    from washfit.core.docs import fill_doc

    @fill_doc
    def plot_chi(results):
        \"\"\"Fig. 4b, c: ...

        Parameters
        ----------
        %(results)s

        %(figure_result)s
        \"\"\"

Entries are plain text: this module imports nothing but the standard library.
"""

from __future__ import annotations

__all__ = ["docdict", "fill_doc"]

#: name -> numpydoc text (its first line unindented, the rest indented relative to it); the
#: entries are at the end of this module, by stage.
docdict: dict[str, str] = {}


def fill_doc(f):
    """Substitute the ``%(name)s`` entries of :data:`docdict` in `f`'s docstring.

    Parameters
    ----------
    f : callable or type
        A function or class whose docstring names entries as ``%(name)s``. [-]

    Returns
    -------
    callable or type
        `f`, its ``__doc__`` filled in (unchanged when it has none, as under ``python -OO``).

    Raises
    ------
    RuntimeError
        When the docstring names an entry that :data:`docdict` lacks, or has a stray ``%``.
    """
    doc = f.__doc__
    if not doc:
        return f
    pad = " " * _indent(doc)
    entries = {name: _indented(text, pad) for name, text in docdict.items()}
    try:
        f.__doc__ = doc % entries
    except (KeyError, TypeError, ValueError) as exc:
        name = getattr(f, "__qualname__", None) or doc.splitlines()[0]
        raise RuntimeError(f"cannot fill the docstring of {name}: {exc!r}") from None
    return f


def _indented(text, pad):
    # Every line after the first moved right by `pad` (blank lines stay empty).
    first, *rest = text.split("\n")
    return "\n".join([first] + [pad + line if line else line for line in rest])


def _cat(*parts):
    # Entries one after the other, a line apart ("" for a blank line between them).
    return "\n".join(part.strip("\n") for part in parts)


def _indent(doc):
    # The smallest indentation of the docstring's lines after the first (which has none).
    widths = [len(line) - len(line.lstrip()) for line in doc.splitlines()[1:] if line.strip()]
    return min(widths, default=0)


# --------------------------------------------------------------------------------------------- core

docdict["ds"] = """
ds : xarray.Dataset
    A canonical run dataset (:func:`washfit.io.canonical.build_dataset`). [-]
"""


# ------------------------------------------------------------------------------------------ records

docdict["runs_csv_written"] = """
Returns
-------
pandas.DataFrame
    The table written. [-]

Raises
------
OSError
    When the file cannot be written; a previous runs.csv is then intact.
"""
docdict["out_dir"] = """
out_dir : str or path-like
    The output folder of ``washfit analyze``. [-]
"""
docdict["record_json"] = """
data : dict
    The file's content. [-]
source : str, optional
    Where it came from, for error messages (default: the file name). [-]
"""


# -------------------------------------------------------------------------------------------- stats

docdict["meta_estimates"] = """
y : array_like, shape (k,)
    Estimates. [any unit]
se : array_like, shape (k,)
    Their standard errors. [unit of y]
X : array_like, shape (k, p), optional
    Design (default: a column of ones, a common mean). [-]
dof : array_like, shape (k,), optional
    Noise degrees of freedom of each s_i² (module docstring); None: known variances. [1]
"""
docdict["meta_raises"] = """
Raises
------
ValueError
    On bad input (see :func:`washfit.stats.meta.cochran_q`).
"""
docdict["tau2_returns"] = _cat(
    """
Returns
-------
float
    τ². [unit of y squared]
""",
    "",
    docdict["meta_raises"],
)


# -------------------------------------------------------------------------------------------- model

docdict["model_coefficients"] = """
omega : array_like
    Excitation angular frequency. [rad s-1]
b : float or array_like
    Restoring coefficient. [kg s-2]
c : float or array_like
    Damping coefficient. [kg s-1]
P : float or array_like
    μ g ρ χ. [N m-2]
"""
docdict["free_plow"] = """
plow_mass : array_like
    Mass of the free plow m = mu <M>. [kg]
velocity : array_like
    Plow velocity v >= 0. [m s-1]
B0 : array_like
    Restoring law slope, b = B0 v. [kg m-1 s-1]
C0 : array_like
    Damping law constant. [m2 kg-1]
v0 : array_like
    Velocity offset of the damping law. [m s-1]
chi : array_like
    Imprint ratio, > 0. [1]
mu : array_like
    Effective friction coefficient, > 0. [1]
rho : array_like
    2-D sand density, > 0. [kg m-2]
g : float, optional
    Gravity. [m s-2]
"""
docdict["law_design"] = """
omega : array_like
    Excitation angular frequency of each run. [rad s-1]
velocity : array_like
    Plow velocity of each run. [m s-1]
plowed_mass : array_like
    Mean plowed mass ⟨M⟩ of each run. [kg]
"""


# ----------------------------------------------------------------------------------------------- io

docdict["interpolator"] = """
half_width : int, default HALF_WIDTH
    Interpolator half-length. [samples]
beta : float, default KAISER_BETA
    Kaiser window shape parameter. [1]
"""
docdict["tdms_path"] = """
path : str or path-like
    A ``.tdms`` file. [-]
"""
docdict["run_dataset_returns"] = """
Returns
-------
xarray.Dataset
    The canonical run dataset (SI units, dim ``time``; see
    ``data_schema/run_dataset.schema.json``).
"""


# ----------------------------------------------------------------------------------------- simulate

docdict["const"] = """
const : Constants
    Model constants (:class:`washfit.simulate.truth.Constants`). [-]
"""
docdict["transfer_params"] = _cat(
    """
omega : float or array_like
    Angular frequency. [rad s-1]
velocity : float
    Plow velocity. [m s-1]
plowed_mass : float
    Mean plowed mass. [kg]
""",
    docdict["const"],
)
docdict["lowpass"] = """
corner_frequency : float
    Corner of the low-pass. [Hz]
sample_rate : float
    Sample rate. [Hz]
"""
docdict["plow_mass_velocity"] = """
plow_mass : float
    Plow mass m. [kg]
velocity : float
    Plow velocity v. [m s-1]
"""
docdict["rng_n"] = """
rng : numpy.random.Generator
    Random source. [-]
n : int
    Number of samples. [1]
"""


# ----------------------------------------------------------------------------------------- profiles

docdict["profiles_outputs"] = """
scans, series : pandas.DataFrame
    scans.csv and series.csv (one row per scan, per series). [-]
summary : washfit.records.results.ProfilesSummary
    profiles.json. [-]
spectra : washfit.records.results.ProfileSpectra
    profiles_spectra.json. [-]
"""


# -------------------------------------------------------------------------------------------- demod

docdict["omega_dt"] = """
omega : float
    Angular frequency. [rad s-1]
dt : float
    Sample interval. [s]
"""
docdict["t0"] = """
t0 : float, default 0
    Time of the first sample. [s]
"""
docdict["whole_periods"] = """
whole_periods : bool, default True
    Use the largest whole number of periods from the start (else every sample). [-]
"""
docdict["n_segments"] = """
n_segments : int, default 16
    Segments for the batch-means error estimate. [1]
"""


# --------------------------------------------------------------------------------------------- laws

docdict["guess_returns"] = """
Returns
-------
lmfit.Parameters
    Starting values of the model's parameters. [-]

Raises
------
FitError
    With fewer than two distinct frequencies.
"""
docdict["groups"] = """
groups : pandas.DataFrame
    The groups table (groups.csv). [-]
"""
docdict["pooling"] = """
pooling : {"random_effects", "weighted", "carried"}
    How the groups are pooled (:data:`washfit.laws.fit.POOLINGS`, or
    :data:`washfit.laws.fit.CARRIED` when the runs' random effects are in the groups' errors,
    :func:`washfit.laws.fit.group_pooling`). [-]
"""
docdict["groups_pooling"] = _cat(docdict["groups"], docdict["pooling"])


# ------------------------------------------------------------------------------------------- design

docdict["runs_constants"] = """
runs : pandas.DataFrame
    The runs table (runs.csv). [-]
constants : washfit.records.results.Constants or dict
    The campaign's constants. [-]
"""


# ------------------------------------------------------------------------------------------- report

docdict["results"] = """
results : Results or str or path-like
    Loaded results (:class:`washfit.report.load.Results`) or a results folder. [-]
"""
docdict["results_raises"] = """
Raises
------
washfit.core.errors.WashfitError
    When `results` is a path that is not a folder.
"""
docdict["figure_result"] = _cat(
    """
Returns
-------
FigureResult
    The figure, or ``figure=None`` and the reason it is left out.
""",
    "",
    docdict["results_raises"],
)
docdict["res"] = """
res : Results
    The campaign's loaded results (:class:`washfit.report.load.Results`). [-]
"""
docdict["constants_or_none"] = """
constants : washfit.records.results.Constants or None
    The campaign's constants. [-]
"""
docdict["constant_lookup"] = _cat(
    docdict["constants_or_none"],
    """
name : str
    Glossary name (``B0``, ``C0``, ``v0``, ``chi``, ``mu``, ``rho``, ``P``). [-]
""",
)
docdict["pages_written"] = """
Returns
-------
int
    Number of pages written. [1]
"""
docdict["sigma_args"] = """
constants : dict or washfit.records.results.Constants
    The constants.json content. [-]
k : numpy.ndarray
    Wavenumbers. [m-1]
m : float
    Plow mass. [kg]
v : float
    Velocity. [m s-1]
"""

# Each entry without the blank lines around it.
docdict.update({name: text.strip("\n") for name, text in docdict.items()})
