"""The analysis tier, resolved once: which lock-in route and which fit route every stage takes.

A tier is chosen by name on the command line (``--tier fast|accurate``) and resolved here, in
the one place that validates it, into a :class:`Tier`; the stages (``transfer``, ``laws``, the
campaign runner) receive that object and read its routes instead of branching on the name:

============  ==========================================  ======================================
tier          demodulation (:mod:`washfit.demod.lockin`)  fits (:mod:`washfit.laws.fit`)
============  ==========================================  ======================================
``fast``      ``"fast"``: block 3-parameter sine fit      groups by closed-form WLS (``"wls"``),
                                                          laws by two weighted lines
                                                          (``"two_stage"``)
``accurate``  ``"accurate"``: nuisance fit (BIC)          groups by lmfit (``"lmfit"``), one
                                                          global weighted fit (``"global"``)
============  ==========================================  ======================================

To add a tier, add one entry to :data:`_TIERS` (routes that exist in lockin and laws); the
stages need no change unless the tier brings a new route. This module imports nothing from
washfit but its errors, so that every stage can import it without an upward import.
"""

from __future__ import annotations

from dataclasses import dataclass

from washfit.core.errors import ConfigError

__all__ = ["TIERS", "Tier", "TierError", "resolve_tier"]


class TierError(ConfigError):
    """An unknown analysis tier (a :class:`ValueError`, like every bad setting)."""


@dataclass(frozen=True)
class Tier:
    """One analysis tier and the routes it selects in each stage.

    Attributes
    ----------
    name : str
        The tier's name, as written in constants.json, runs.csv and the cache key. [-]
    demodulation : str
        Lock-in route: ``"fast"`` or ``"accurate"`` (:func:`washfit.demod.lockin.demodulate`). [-]
    group_engine : str
        Per-(⟨M⟩, v) group fit: ``"wls"`` (closed form) or ``"lmfit"``
        (:func:`washfit.laws.fit.fit_groups`). [-]
    laws_route : str
        Campaign laws: ``"two_stage"`` (weighted lines through the groups) or ``"global"``
        (one weighted fit of every H run, :func:`washfit.laws.fit.global_fit`). [-]
    """

    name: str
    demodulation: str
    group_engine: str
    laws_route: str

    def __str__(self):
        return self.name


_TIERS = {
    "fast": Tier("fast", demodulation="fast", group_engine="wls", laws_route="two_stage"),
    "accurate": Tier(
        "accurate", demodulation="accurate", group_engine="lmfit", laws_route="global"
    ),
}

#: Names of the tiers, fastest first.
TIERS = tuple(_TIERS)


def resolve_tier(tier):
    """The :class:`Tier` of a name (a Tier is returned as it is).

    Parameters
    ----------
    tier : str or Tier
        ``"fast"`` or ``"accurate"``. [-]

    Returns
    -------
    Tier

    Raises
    ------
    TierError
        When `tier` names no tier (a :class:`ValueError`).
    """
    if isinstance(tier, Tier):
        return tier
    try:
        return _TIERS[tier]
    except (KeyError, TypeError):
        raise TierError(f"unknown tier {tier!r}: use one of {', '.join(TIERS)}") from None
