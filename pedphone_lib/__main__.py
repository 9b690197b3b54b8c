"""Command line: ``python -m pedphone_lib {generate,reproduce,seeds,evaluate} ...``."""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pedphone_lib", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)

    g = sub.add_parser("generate", help="write the synthetic corpora of a profile")
    g.add_argument("--profile", default="full", choices=["smoke", "full"])
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--out", default=None, help="output folder (default: data/synthetic/<profile>-s<seed>)")
    g.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")

    r = sub.add_parser("reproduce", help="run every notebook in order with papermill")
    r.add_argument("--profile", default="full", choices=["smoke", "full"])
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--only", nargs="*", default=None, help="notebook name prefixes, e.g. 00 01")
    r.add_argument("--kernel", default="pedphone")

    sd = sub.add_parser("seeds", help="run the workbook once per seed and judge the paper's claims over them")
    sd.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    sd.add_argument("--profile", default="full", choices=["smoke", "full"])
    sd.add_argument("--only", nargs="*", default=None, help="notebook name prefixes, e.g. 00 01")
    sd.add_argument("--kernel", default="pedphone")
    sd.add_argument("--aggregate-only", action="store_true",
                    help="judge the claims over the seeds already run, running nothing")

    e = sub.add_parser("evaluate", help="train the pipeline on one dataset, evaluate on another")
    e.add_argument("--train", required=True, help="DATASET spec, e.g. stanford40:ROOT or pedphone:DIR")
    e.add_argument("--test", required=True)
    e.add_argument("--classes", nargs="*", default=None)
    e.add_argument("--out", default=None)
    e.add_argument("--seed", type=int, default=0)

    args = ap.parse_args(argv)
    if args.cmd == "generate":
        from .data.synthetic import generate_all

        generate_all(profile=args.profile, seed=args.seed, out=args.out, workers=args.workers)
    elif args.cmd == "reproduce":
        from .runner import NotebookFailed, reproduce

        try:
            reproduce(profile=args.profile, seed=args.seed, only=args.only, kernel=args.kernel)
        except NotebookFailed as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
    elif args.cmd == "seeds":
        from .paths import seeds_dir
        from .runner import NotebookFailed, aggregate_seeds, reproduce_seeds

        try:
            if args.aggregate_only:
                aggregate_seeds(seeds_dir(args.profile))
            else:
                reproduce_seeds(args.seeds, profile=args.profile, kernel=args.kernel, only=args.only)
        except (NotebookFailed, FileNotFoundError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
        print(f"claims over the seeds: {seeds_dir(args.profile) / 'claims.md'}")
    elif args.cmd == "evaluate":
        from .evaluate import evaluate_cli

        return evaluate_cli(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
