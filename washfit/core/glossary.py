"""One glossary of names: the reference paper's symbols as code, schema and report use them.

Every constant, per-run quantity and dataset variable that washfit reports is named here once,
with its unit (UDUNITS string), the paper's symbol (for figure labels) and a one-line meaning.
The schema (``data_schema/``), the result files (``constants.json``, ``runs.csv``) and the report
all take their names, units and labels from this table.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SYMBOLS", "G", "Symbol", "label", "symbol"]

#: Standard gravity. [m s-2]
G = 9.81


@dataclass(frozen=True)
class Symbol:
    """A named quantity.

    Attributes
    ----------
    name : str
        Name in code, files and schema.
    unit : str
        UDUNITS unit string ("1" for dimensionless).
    tex : str
        The paper's symbol, as matplotlib mathtext.
    meaning : str
        One line.
    """

    name: str
    unit: str
    tex: str
    meaning: str


_TABLE = [
    # Constants of the lift-force laws (campaign level).
    Symbol("B0", "kg m-1 s-1", r"$B_0$", "slope of the restoring coefficient, b = B0 v"),
    Symbol(
        "C0",
        "m2 kg-1",
        r"$C_0$",
        "constant of the damping law c = C0 mu <M> g rho chi v / (v + v0)^2",
    ),
    Symbol(
        "v0",
        "m s-1",
        r"$v_0$",
        "velocity offset of the crossover, omega_c = (v + v0) / sqrt(C0 <M>)",
    ),
    Symbol("chi", "1", r"$\chi$", "imprint ratio, h_n = chi y"),
    Symbol("mu", "1", r"$\mu$", "effective friction coefficient, <f_l> = mu <M> g"),
    Symbol(
        "rho", "kg m-2", r"$\rho$", "2-D density of the sand (bulk density x packing x blade width)"
    ),
    Symbol(
        "P", "N m-2", r"$P=\mu g\rho\chi$", "the product through which mu, g, rho and chi enter H"
    ),
    # Per (<M>, v) group and per run.
    Symbol(
        "b", "kg s-2", r"$b$", "restoring coefficient of the lift, f_l = mu M g - b y - c dy/dt"
    ),
    Symbol("c", "kg s-1", r"$c$", "damping coefficient of the lift"),
    Symbol(
        "omega_c",
        "rad s-1",
        r"$\omega_c$",
        "crossover angular frequency, where H is real and |H| minimal",
    ),
    Symbol(
        "H", "N m-1", r"$H=f_l/y$", "transfer function of the lift over the plow height (flat bed)"
    ),
    Symbol(
        "G",
        "N m-1",
        r"$G=f_l/h_{n-1}$",
        "transfer function of the lift over the previous bed (y = 0)",
    ),
    Symbol("omega", "rad s-1", r"$\omega$", "excitation angular frequency, omega = v k"),
    Symbol("k", "m-1", r"$k$", "wavenumber"),
    Symbol("velocity", "m s-1", r"$v$", "imposed horizontal velocity of the plow tip"),
    Symbol(
        "plowed_mass", "kg", r"$\langle M\rangle$", "mean mass of sand held in front of the blade"
    ),
    Symbol("plow_mass", "kg", r"$m$", "mass of the free plow"),
    # Stability.
    Symbol("sigma", "1", r"$\sigma$", "growth rate per passage, ln |h_n / h_{n-1}|"),
    Symbol("k_star", "m-1", r"$k^*$", "fastest-growing wavenumber"),
    Symbol("v_c", "m s-1", r"$v_c$", "critical velocity, the lowest v at which max sigma > 0"),
    Symbol("wavelength", "m", r"$\lambda$", "wavelength, 2 pi / k"),
    # Dataset variables.
    Symbol("lift", "N", r"$f_l$", "vertical lift force on the blade (sum of the two sensors)"),
    Symbol("plow_height", "m", r"$y$", "plow tip height, up positive"),
    Symbol(
        "bed_ahead",
        "m",
        r"$h_{n-1}$",
        "bed height met by the plow tip (front telemeter, tip frame)",
    ),
    Symbol(
        "bed_behind", "m", r"$h_n$", "bed height left by the plow tip (rear telemeter, tip frame)"
    ),
]

SYMBOLS: dict[str, Symbol] = {s.name: s for s in _TABLE}


def symbol(name):
    """Return the :class:`Symbol` called `name`.

    Parameters
    ----------
    name : str
        A name of the glossary.

    Returns
    -------
    Symbol

    Raises
    ------
    KeyError
        When `name` is not in the glossary.
    """
    try:
        return SYMBOLS[name]
    except KeyError:
        raise KeyError(f"{name!r} is not in washfit's glossary") from None


def label(name, unit=True):
    """Axis label for `name`: the paper's symbol and the unit in square brackets.

    Parameters
    ----------
    name : str
        A name of the glossary.
    unit : bool, default True
        Append the unit.

    Returns
    -------
    str
        Mathtext, e.g. ``"$v_c$ [m s-1]"``.

    Raises
    ------
    KeyError
        When `name` is not in the glossary.
    """
    s = symbol(name)
    if not unit or s.unit == "1":
        return s.tex
    return f"{s.tex} [{s.unit}]"
