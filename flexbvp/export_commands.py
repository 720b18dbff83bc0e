"""The ``flexbvp export`` and ``flexbvp plot`` subcommands: their arguments, and the library calls
they make (:func:`flexbvp.export.export`, :func:`flexbvp.redraw.redraw`).

Only argument parsing lives here, so that ``flexbvp --help`` imports no numerics; the values are
checked by the library calls, which say what is wrong in one line (exit 2).
"""

from __future__ import annotations

import sys

__all__ = ["add_parsers"]


def _progress(quiet: bool):
    if quiet:
        return None
    return lambda message: print(message, file=sys.stderr, flush=True)


def _command_export(args) -> int:
    from .export import export

    count = export(
        args.folder,
        args.output,
        rate=args.rate,
        dt=args.dt,
        fmt=args.format,
        columns=args.columns,
    )
    if args.output is not None:
        print(f"{count} rows -> {args.output}", file=sys.stderr)
    return 0


def _command_plot(args) -> int:
    from .redraw import redraw

    written = redraw(args.folder, fmt=args.format, progress=_progress(args.quiet))
    if not args.quiet:
        print(f"{len(written)} figures -> {written[0].parent}", file=sys.stderr)
    return 0


def add_parsers(commands) -> None:
    """Add ``export`` and ``plot`` to the subcommands of the ``flexbvp`` parser."""
    export = commands.add_parser(
        "export", help="a plan at a controller's rate: csv, npz, mat or a joint trajectory (json)"
    )
    export.add_argument("folder", metavar="OUT", help="an output folder of flexbvp solve")
    export.add_argument(
        "-o", "--output", metavar="FILE", help="the file to write (default: stdout, csv and json)"
    )
    step = export.add_mutually_exclusive_group()
    step.add_argument("--rate", type=float, metavar="HZ", help="rows per second (default 1000)")
    step.add_argument("--dt", type=float, metavar="S", help="the time step in seconds")
    export.add_argument(
        "--format", help="csv, npz, mat or json (default: from the suffix of -o, else csv)"
    )
    export.add_argument(
        "--columns",
        metavar="A,B,...",
        help="columns to write (theta stands for theta_1, theta_2, ...); not for json",
    )
    export.set_defaults(run=_command_export)

    plot = commands.add_parser("plot", help="redraw the figures of an output folder (no solve)")
    plot.add_argument("folder", metavar="OUT", help="an output folder of flexbvp solve")
    plot.add_argument("--format", default="png", help="png, svg or pdf (default png)")
    plot.add_argument("--quiet", action="store_true", help="no progress on stderr")
    plot.set_defaults(run=_command_plot)
