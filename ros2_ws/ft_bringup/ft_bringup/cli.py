"""``ft``: the project's command line (run scenarios, the paper's table, logs, the live graph).

Exit codes: ``ft_bringup.exit_codes`` (the README's table): 0 done; 1 the run failed (lost peer, the
plant's own safe stop, a damaged log); 2 bad input (scenario, arguments, output path, log), with one
line on stderr naming the file, field and value; 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from ft_bringup.run_pipeline import run_scenario
from ft_scenario.scenario import ScenarioError, load_scenario, shipped_scenarios

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a scenario (or 'paper': every paper scenario and the claims table)",
        description="Run SCENARIO (a shipped name or a YAML path) and write run.mcap, scenario.yaml, "
        "summary.json and figures/ into --out. 'ft run paper' runs the paper's scenarios and writes "
        "paper_report.md. Shipped: " + ", ".join(shipped_scenarios()),
    )
    p.add_argument("scenario", help="shipped scenario name, path to a scenario YAML, or 'paper'")
    p.add_argument("--runner", choices=("direct", "graph"), default="direct",
                   help="direct: all cores in one loop (default); graph: the ROS 2 node graph")
    p.add_argument("--out", default=None, help="output directory (default runs/<scenario>)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scenario field, e.g. --set faults.0.time_s=5.0 (repeatable)")
    p.add_argument("--domain-id", type=int, default=None, help="graph runner: ROS_DOMAIN_ID (default: a free one)")
    p.add_argument("--processes", choices=("separate", "composed"), default="separate",
                   help="graph runner: one OS process per node (default) or all in one process")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--print-report", action="store_true",
                   help="'paper': also print the whole paper_report.md (default: a short table and its path)")


def _cmd_run(args: argparse.Namespace) -> int:
    from ft_bringup import exit_codes, output_paths, run_budget  # noqa: PLC0415

    if args.scenario == "paper":
        from ft_bringup.paper import run_paper  # noqa: PLC0415

        out = output_paths.check_out_dir(args.out or "runs/paper")
        return run_paper(out, runner=args.runner, overrides=args.overrides,
                         figures=not args.no_figures, quiet=args.quiet, print_report=args.print_report)
    if args.out is not None:
        output_paths.check_out_dir(args.out, create=False)
    scenario = load_scenario(args.scenario, args.overrides)
    out = Path(args.out) if args.out is not None else output_paths.default_out_dir(
        scenario.name or Path(args.scenario).stem)
    output_paths.check_out_dir(out, create=False)
    run_budget.check_budget(scenario, out, source=args.scenario)
    output_paths.check_out_dir(out)
    summary = run_scenario(scenario, out, args.runner, domain_id=args.domain_id, processes=args.processes,
                           figures=not args.no_figures, quiet=args.quiet)
    if summary is None:
        return EXIT_FAILED
    if not args.quiet:
        print(json.dumps({k: summary[k] for k in ("scenario", "stages", "peak_ee_deviation_m",
                                                  "ee_rms_error_after_recovery_m", "final_ee_error_m", "success",
                                                  "safe_stop", "wall_time_s")}, indent=2))
        print(f"wrote {out}/run.mcap, summary.json, scenario.yaml" + ("" if args.no_figures else ", figures/"))
    failure = exit_codes.run_failure(summary)
    if failure:
        print(f"ft run: the run failed: {failure}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="rebuild summary.json and figures/ from a run log alone",
                       description="Rebuild summary.json, scenario.yaml and figures/ of a run from its MCAP log.")
    p.add_argument("log", help="a run.mcap written by ft run")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--no-figures", action="store_true")
    p.add_argument("--allow-partial", action="store_true",
                   help="exit 0 on a truncated, corrupt or incomplete log too (what is missing is still said)")
    p.add_argument("--animate", action="store_true", help="also draw the arm over time into OUT/animation.gif")


def _cmd_report(args: argparse.Namespace) -> int:
    from ft_bringup import output_paths  # noqa: PLC0415
    from ft_bringup.run_pipeline import write_run_outputs  # noqa: PLC0415
    from ft_bringup.run_record import RunLogError  # noqa: PLC0415

    output_paths.check_out_dir(args.out)
    try:
        summary = write_run_outputs(args.out, None, None, figures=not args.no_figures, log_path=args.log)
        if args.animate:
            from ft_bringup.animation import write_animation  # noqa: PLC0415
            from ft_bringup.run_record import load_run  # noqa: PLC0415

            print(f"wrote {write_animation(load_run(args.log), Path(args.out) / 'animation.gif')}", file=sys.stderr)
    except RunLogError as exc:
        raise CliError(str(exc)) from None
    print(json.dumps(summary, indent=2))
    if summary.get("log_damage"):
        print(f"ft report: {args.log}: damaged log: {summary['log_damage']}; the summary covers what is readable"
              + ("" if args.allow_partial else " (exit 1; --allow-partial to accept it)"), file=sys.stderr)
        return EXIT_OK if args.allow_partial else EXIT_FAILED
    return EXIT_OK


def _add_bag_tools(sub: argparse._SubParsersAction) -> None:
    from ft_bringup.bag import tools  # noqa: PLC0415

    p = sub.add_parser("info", help="topics, types, counts and duration of a log (like ros2 bag info)")
    tools.add_info_arguments(p)
    p.set_defaults(func=tools.run_info)
    p = sub.add_parser("recover", help="write a clean copy of a log whose writer was killed")
    tools.add_recover_arguments(p)
    p.set_defaults(func=tools.run_recover)


#: The subcommand being parsed (set by ``main``): the modules of the others are not imported.
_COMMAND: str | None = None


def _add_optional(sub: argparse._SubParsersAction, name: str, module: str, help_text: str) -> None:
    """Subcommands whose modules carry their own arguments (graph, replay, bench, campaign)."""
    import importlib  # noqa: PLC0415

    if _COMMAND is not None and _COMMAND != name:  # listed in --help; its arguments are not needed
        sub.add_parser(name, help=help_text, description=help_text)
        return
    try:
        mod = importlib.import_module(f"ft_bringup.{module}")
    except ImportError as exc:  # pragma: no cover - only while a module is missing
        reason = str(exc)
        p = sub.add_parser(name, help=f"{help_text} (unavailable: {reason})")
        p.set_defaults(func=lambda _a: _unavailable(name, reason))
        return
    p = sub.add_parser(name, help=help_text, description=help_text)
    getattr(mod, f"add_{name}_arguments")(p)
    p.set_defaults(func=getattr(mod, f"run_{name}"))


def _unavailable(name: str, reason: str) -> int:
    raise CliError(f"not available in this installation ({reason})")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ft",
        description="Fault-tolerant manipulator control: run the paper's scenarios through the cores "
        "(direct) or the ROS 2 node graph, and work with their MCAP logs.",
    )
    parser.add_argument("--network", choices=("loopback", "open"), default=None,
                        help="DDS of every process started: loopback only (default; the shipped Fast DDS "
                        "profile, also $FT_NETWORK) or open (Fast DDS defaults, subnet discovery)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_run(sub)
    _add_report(sub)
    _add_bag_tools(sub)
    _add_optional(sub, "launch", "graph_runner", "start the node graph paced in real time until Ctrl-C")
    _add_optional(sub, "replay", "player", "republish a log on live topics, or re-run the supervisor on it")
    _add_optional(sub, "bench", "bench", "time the graph against bare rclpy round trips")
    _add_optional(sub, "campaign", "campaign", "run a grid or Monte Carlo campaign of scenarios on Dask")
    _add_optional(sub, "animate", "animation", "draw the arm of a run log over time into a GIF or MP4")
    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.set_defaults(func=lambda _a: print("\n".join(shipped_scenarios())) or EXIT_OK)
    return parser


def _one_line(text: str) -> str:
    """``text`` with its control characters escaped (a value may hold a newline): one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def main(argv: Sequence[str] | None = None) -> int:
    global _COMMAND
    words = list(sys.argv[1:] if argv is None else argv)
    _COMMAND = words[0] if words and not words[0].startswith("-") else None
    parser = build_parser()
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    try:
        from ft_bringup import network  # noqa: PLC0415

        network.apply(os.environ, args.network)  # before this process's first DDS participant
        if args.command == "run":
            return _cmd_run(args)
        if args.command == "report":
            return _cmd_report(args)
        return int(func(args) or 0)
    except (ScenarioError, CliError) as exc:
        print(f"ft {args.command}: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:  # bad arguments found below the CLI (e.g. --domain-id out of range)
        print(f"ft {args.command}: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_USAGE
    except RuntimeError as exc:  # a graph run that could not start or finish (GraphRunError)
        print(f"ft {args.command}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except OSError as exc:  # the machine, not the input (disk full, a file vanished): the run failed
        print(f"ft {args.command}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"\nft {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
