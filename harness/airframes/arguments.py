"""``harness aircraft``'s arguments, apart from the command so that ``harness --help`` stays
cheap: the command itself (:mod:`harness.airframes.command`) and the aircraft search
(:mod:`harness.config.search`) load JSBSim and python-control, imported only when it runs."""

from pathlib import Path

DEFAULT_SPEEDS = "5:400:5"
DEFAULT_ALTITUDE_M = 1000.0  # the shipped profiles' altitude


def add_parser(sub) -> None:
    aircraft = sub.add_parser("aircraft", help="bring in a JSBSim model: trim scan, proposed profile, designed and checked gains")
    actions = aircraft.add_subparsers(dest="aircraft_command", parser_class=type(aircraft), metavar="ACTION", required=True)
    new = actions.add_parser(
        "new", help="scan where MODEL trims, propose its envelope, design and check its gains, write OUT/profiles/NAME.toml if they pass",
    )
    new.add_argument(
        "model", metavar="MODEL",
        help="JSBSim model name: the first D/models/aircraft/MODEL/MODEL.xml in the --aircraft-path dirs, then $HARNESS_AIRCRAFT_PATH, "
        "then the package's aircraft/ (written as [model] source = \"path\"); else a model bundled with JSBSim (source = \"bundled\")",
    )
    new.add_argument("--out", default=".", metavar="DIR", help="writes DIR/profiles/NAME.toml and the gains report in DIR/gains/NAME/ (default: .)")
    new.add_argument("--altitude", type=float, default=DEFAULT_ALTITUDE_M, metavar="M", help=f"altitude of the scan and the design points, m (default {DEFAULT_ALTITUDE_M:g})")
    new.add_argument("--aircraft-path", action="append", default=[], metavar="DIR", help="search DIR for MODEL (DIR/models/aircraft/MODEL/MODEL.xml, engines in DIR/models/engine/) before $HARNESS_AIRCRAFT_PATH, the package's and JSBSim's (repeatable)")
    new.add_argument("--name", metavar="NAME", help="profile name (default: MODEL)")
    new.add_argument("--speeds", default=DEFAULT_SPEEDS, metavar="LO:HI:STEP", help=f"airspeeds scanned, m/s (default {DEFAULT_SPEEDS})")
    new.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="replace a proposed value by its key in the profile, e.g. design.roll_bandwidth_rad_s=2 or defaults.collision_radius_m=300 (repeatable)",
    )
    new.add_argument("--force", action="store_true", help="replace an existing OUT/profiles/NAME.toml")
    new.set_defaults(func=cmd_aircraft_new)


def cmd_aircraft_new(args) -> int:
    from harness.airframes.command import aircraft_new
    from harness.config.search import extra_dirs
    from harness.output.progress import progress_printer

    return aircraft_new(
        args.model, Path(args.out), args.altitude, extra_dirs(args.aircraft_path), args.name, args.speeds, args.set, args.force,
        progress_of=progress_printer,
    )
