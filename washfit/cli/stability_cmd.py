"""``washfit stability``: critical velocity and fastest mode from a constants file."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from washfit.core.atomic import write_json
from washfit.core.errors import StabilityError

log = logging.getLogger(__name__)


def register(subparsers):
    p = subparsers.add_parser(
        "stability",
        help="v_c(m) and k* from fitted constants (writes stability.json)",
        description=(
            "Predict the critical velocity v_c and the fastest-growing wavenumber k* of the "
            "free plow from a constants.json (as `washfit analyze` writes it), inside a "
            "validity domain of v and k; results outside it are flagged as extrapolations."
        ),
    )
    p.add_argument("--constants", required=True, metavar="FILE", help="constants.json")
    p.add_argument(
        "--plow-mass", required=True, nargs="+", type=float, metavar="M", help="plow masses [kg]"
    )
    p.add_argument(
        "--velocity",
        nargs="+",
        type=float,
        metavar="V",
        default=None,
        help="velocities at which to report k*(m, v) [m s-1]",
    )
    p.add_argument(
        "--out", required=True, metavar="FILE.json", help="output file (stability.json format)"
    )
    p.add_argument(
        "--v-range",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        default=None,
        help="validity domain in velocity [m s-1] (default: the constants file's, else 0.2 2)",
    )
    p.add_argument(
        "--k-range",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        default=None,
        help="validity domain in wavenumber [m-1] (default: the constants file's, else 10 125)",
    )
    p.add_argument("--track-length", type=float, default=5.0, help="track length L [m] (default 5)")
    p.add_argument("--samples", type=int, default=400, help="Monte-Carlo samples for uncertainties")
    p.add_argument("--seed", type=int, default=0, help="seed of the Monte-Carlo sampler")
    p.set_defaults(func=run)


def _domain(args, constants):
    dom = {}
    # The campaign's own ranges, when the constants file records them.
    for key in ("domain", "validity_domain"):
        d = constants.get(key)
        if isinstance(d, dict):
            dom.update({k: d[k] for k in ("velocity", "wavenumber") if k in d})
    if args.v_range:
        dom["velocity"] = list(args.v_range)
    if args.k_range:
        dom["wavenumber"] = list(args.k_range)
    return dom or None


def run(args):
    from washfit.model.stability import stability_report

    path = Path(args.constants)
    try:
        constants = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StabilityError(f"{path}: no such constants file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise StabilityError(f"{path}: not a JSON constants file ({exc})") from None
    if not isinstance(constants, dict):
        raise StabilityError(f"{path}: expected a JSON object of constants")
    try:
        rep = stability_report(
            constants,
            args.plow_mass,
            velocities=args.velocity,
            domain=_domain(args, constants),
            track_length=args.track_length,
            n_samples=args.samples,
            seed=args.seed,
        )
    except StabilityError as exc:
        raise StabilityError(f"{path}: {exc}") from None
    rep["constants_file"] = str(path)
    write_json(args.out, rep)
    for e in rep["critical_velocity"]:
        vc = "-" if e["v_c"] is None else f"{e['v_c']:.4g} m/s"
        ks = "-" if e["k_star"] is None else f"{e['k_star']:.4g} m-1"
        print(f"m = {e['plow_mass']:g} kg: v_c = {vc}, k* = {ks} [{e['status']}]")
    pl = rep["power_law"]
    if pl.get("exponent") is not None:
        print(
            f"v_c ~ m^{pl['exponent']:.3f} +- {pl['exponent_stderr']:.3f} over m in "
            f"{pl['mass_range']} kg"
        )
    if rep["status"] != "ok":
        print(f"stability undetermined: {rep['reason']}")
    print(f"wrote {args.out}")
    return 0
