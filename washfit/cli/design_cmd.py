"""``washfit design OUT_DIR --target NAME --runs N --out NEXT.toml``: which runs to do next.

Reads the analysed campaign (``constants.json`` and ``runs.csv`` in OUT_DIR, as ``washfit analyze``
writes them), chooses the N runs that minimise the target's predicted variance over a feasible
grid (:mod:`washfit.design.optimal`), writes them as a campaign config ``washfit simulate`` runs and
the rig's operator reads (with a JSON and a CSV of the same runs: each run's role, whether it lies
inside the runs the laws were fitted on and how far outside, and the laws' prediction there), and
prints the target's predicted stderr now and after. The runs chosen stay inside the fitted runs
unless ``--extend`` says by how much they may leave them; for v_c and k_star, ``--test-runs`` of
them stand at the onset (:mod:`washfit.design.evidence`).
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)

#: Velocities of the default grid: the laws' validity domain (0.2-2 m/s). [m s-1]
VELOCITIES = (0.2, 0.3, 0.5, 0.8, 1.2, 1.6, 2.0)
#: Plowed masses of the default grid (with the campaign's own). [kg]
MASSES = (0.3, 0.58, 1.0, 1.5)


def register(subparsers):
    p = subparsers.add_parser(
        "design",
        help="choose the next runs that shrink a target's uncertainty (writes a TOML)",
        description=(
            "From an analysed campaign's fitted constants and measured per-run noise, "
            "choose the N runs (scene, v, <M>, omega, duration) that minimise the "
            "predicted variance of a target (B0, C0, v0, v_c or k_star, or a weighted "
            "set like 'v_c:2,v0:1'), each excitation between lap harmonics on a record of "
            "whole laps; write them as a campaign config `washfit simulate` runs."
        ),
    )
    p.add_argument("out_dir", metavar="OUT_DIR", help="folder of a `washfit analyze` output")
    p.add_argument(
        "--target",
        required=True,
        metavar="NAME",
        help="B0, C0, v0, v_c or k_star (the last two at --plow-mass), or 'v_c:2,v0:1'",
    )
    p.add_argument(
        "--plow-mass",
        type=float,
        default=None,
        metavar="M",
        help="plow mass m of v_c and k_star [kg]",
    )
    p.add_argument("--runs", type=int, required=True, metavar="N", help="runs to add")
    p.add_argument("--out", required=True, metavar="NEXT.toml", help="the designed campaign config")
    p.add_argument(
        "--scene",
        default="imposed_flat",
        metavar="S",
        help="scene of the runs: one the scene registry feeds to the fisher stage "
        "(default imposed_flat; rippled_horizontal counts only when the campaign "
        "fits G with H)",
    )
    p.add_argument(
        "--velocities",
        nargs="+",
        type=float,
        default=None,
        metavar="V",
        help="velocities the rig may run [m s-1] (default the campaign's and "
        f"{' '.join(map(str, VELOCITIES))}, with v_c for v_c and k_star when --masses is "
        "not given either)",
    )
    p.add_argument(
        "--masses",
        nargs="+",
        type=float,
        default=None,
        metavar="M",
        help="plowed masses <M> it may hold [kg] (default the campaign's and "
        f"{' '.join(map(str, MASSES))}, with m/mu for v_c and k_star when --velocities is "
        "not given either)",
    )
    p.add_argument(
        "--omega-range",
        nargs=2,
        type=float,
        default=None,
        metavar=("LO", "HI"),
        help="excitations the stage can impose [rad s-1] (default: any; the candidates lie "
        "over omega_c/4 .. 8 omega_c of each (v, <M>), within the fitted runs)",
    )
    p.add_argument(
        "--max-duration",
        type=float,
        default=300.0,
        metavar="S",
        help="longest record [s] (default 300)",
    )
    p.add_argument(
        "--min-duration",
        type=float,
        default=30.0,
        metavar="S",
        help="shortest record [s] (default 30)",
    )
    p.add_argument(
        "--criterion",
        choices=("c", "D"),
        default="c",
        help="c: the target's variance (default); D: log det of the information",
    )
    p.add_argument(
        "--max-repeats",
        type=int,
        default=None,
        metavar="K",
        help="most times one (v, <M>, omega) may be chosen (default: no limit)",
    )
    p.add_argument("--sample-rate", type=float, default=100.0, help="DAQ rate [Hz] (default 100)")
    p.add_argument("--track-length", type=float, default=5.0, help="track length L [m] (default 5)")
    p.add_argument("--amplitude", type=float, default=0.002, help="stage amplitude A_y [m]")
    p.add_argument(
        "--noise-duration-exponent",
        type=float,
        default=0.0,
        metavar="E",
        help="stderr of a run scales as (T_ref/T)^E (default 0: as measured, whatever "
        "the record's length, like the simulator's granular noise)",
    )
    p.add_argument(
        "--extend",
        nargs="+",
        default=None,
        metavar="F",
        help="let the runs chosen reach beyond the runs the laws were fitted on: a factor in "
        "every dimension ('2'), or per dimension ('omega=2.2', 'v=1.2', 'M=1.5'; 'inf': no "
        "limit); the output says that the design extrapolates, and how far its runs reach "
        "(default: inside the fitted runs only; the paper's design for a campaign without any)",
    )
    p.add_argument(
        "--test-runs",
        type=int,
        default=None,
        metavar="K",
        help="runs among the N at the onset of v_c (v near v_c, <M> = m/mu, omega near k* v), "
        "where the target is decided, whether or not the fitted runs reach it: the laws' "
        "prediction there is given to test (default N // 4 for v_c and k_star, else 0)",
    )
    p.add_argument(
        "--json",
        default=None,
        metavar="FILE",
        help="the design as JSON: targets, onset, region, each run's role, validity and the "
        "laws' prediction (default NEXT.json beside --out)",
    )
    p.add_argument(
        "--csv",
        default=None,
        metavar="FILE",
        help="the designed runs as a table, one row a run (default NEXT.csv beside --out)",
    )
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from washfit.core import atomic
    from washfit.design.campaign import design_from_outputs

    res = design_from_outputs(
        args.out_dir,
        args.target,
        args.runs,
        plow_mass=args.plow_mass,
        scene=args.scene,
        velocities=args.velocities,
        masses=args.masses,
        default_velocities=VELOCITIES,
        default_masses=MASSES,
        omega_range=args.omega_range,
        max_duration=args.max_duration,
        min_duration=args.min_duration,
        kind=args.criterion,
        max_repeats=args.max_repeats,
        sample_rate=args.sample_rate,
        track_length=args.track_length,
        amplitude=args.amplitude,
        duration_exponent=args.noise_duration_exponent,
        extend=args.extend,
        test_runs=args.test_runs,
    )
    out = Path(args.out)
    js = Path(args.json) if args.json else out.with_suffix(".json")
    csv = Path(args.csv) if args.csv else out.with_suffix(".csv")
    atomic.write_text(out, res["toml"])
    atomic.write_json(js, res["record"])
    atomic.write_text(csv, res["csv"])
    for line in res["summary"]:
        print(line)
    print(f"wrote {len(res['runs'])} runs to {out} (and {js}, {csv})")
    return 0
