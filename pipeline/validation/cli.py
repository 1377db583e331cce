"""`tallow validate [CASE...] [--list] [--json] [--quick]`: run cases of the registry, print a table."""

from __future__ import annotations

import json

from pipeline.errors import BadInput

from .registry import CASES


def run_cli(args) -> int:
    from solver import runtime

    if args.list:
        for name, case in CASES.items():
            print(f"{name:14s} {case.description}")
        return 0
    names = args.cases or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        raise BadInput(f"validate: unknown case(s) {unknown}; expected some of {list(CASES)}")
    runtime.init(args.arch)
    results = [CASES[n](args.quick, args.arch) for n in names]
    if args.json:
        print(json.dumps([r.public() for r in results], indent=2))
    else:
        print(f"{'case':14s} {'metric':48s} {'error':>10s} {'tol':>7s} {'pass':>5s} {'particles':>9s} {'wall s':>7s}")
        for r in results:
            print(
                f"{r.case:14s} {r.metric[:48]:48s} {r.error:10.4g} {r.tolerance:7.3g} {str(r.passed):>5s} "
                f"{r.particles:9d} {r.wall_s:7.1f}"
            )
            print(f"{'':14s} {r.details}")
    return 0 if all(r.passed for r in results) else 1
