"""What the gallery's examples share: the shipped example campaign, analysed once per build.

Not an example itself (the gallery runs only ``plot_*.py``). The first example that asks for the
analysed campaign runs ``washfit analyze`` on ``synthetic_data/example_campaign`` into
``docs/_build/example_out``; the examples after it in the same build reuse the folder. A later
build analyses again, from washfit's run cache in that folder: only what changed (a run file,
washfit's code) is recomputed, so the outputs are always those of the code being documented.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: The shipped example campaign (raw TDMS and CSV runs).
CAMPAIGN = ROOT / "synthetic_data" / "example_campaign"
#: Where the examples' analysis of it is kept between builds.
OUT = ROOT / "docs" / "_build" / "example_out"


@functools.cache
def analysed_campaign():
    """The output folder of ``washfit analyze`` on the example campaign (no report).

    Returns
    -------
    pathlib.Path
        Relative to the working directory (docs/examples/ when the gallery runs the examples).

    Raises
    ------
    RuntimeError
        When the analysis fails.
    """
    from washfit.cli import main

    code = main(["analyze", str(CAMPAIGN), "--out", str(OUT), "-q", "--no-report"])
    if code != 0:
        raise RuntimeError(f"washfit analyze {CAMPAIGN} failed (exit status {code})")
    return Path(os.path.relpath(OUT))
