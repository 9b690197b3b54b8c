"""Command line: ``python -m pedphone_lib {setup,generate,reproduce,seeds,evaluate,fit,predict,student,grade,
lab-pack,lab-unpack} ...``.

Each command imports its module when it runs: ``setup`` must work with a bare Python, before
the pinned packages exist, and the other commands then load only what they use.
"""
from __future__ import annotations

import argparse
import sys

from .device import passive_thread_waiting


def main(argv: list[str] | None = None) -> int:
    passive_thread_waiting()     # before any command loads torch
    ap = argparse.ArgumentParser(prog="python -m pedphone_lib", description=__doc__)
    sub = ap.add_subparsers(dest="cmd", required=True)

    g = sub.add_parser("generate", help="write the synthetic corpora of a profile")
    g.add_argument("--profile", default="full", choices=["smoke", "class", "full"])
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--out", default=None, help="output folder (default: data/synthetic/<profile>-s<seed>)")
    g.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    g.add_argument("--scene", action="store_true",
                   help="write the street-scene video with several pedestrians and its ground truth instead")
    g.add_argument("--people", type=int, default=None, help="--scene: number of pedestrians (default: the profile's)")
    g.add_argument("--frames", type=int, default=None, help="--scene: number of frames (default: the profile's)")

    r = sub.add_parser("reproduce", help="run every notebook in order with papermill")
    r.add_argument("--profile", default="full", choices=["smoke", "class", "full"])
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--only", nargs="*", default=None, help="notebook name prefixes, e.g. 00 01")
    r.add_argument("--kernel", default="pedphone")
    r.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads in the notebooks that take them (1 when other jobs share the cores)")

    sd = sub.add_parser("seeds", help="run the workbook once per seed and judge the paper's claims over them")
    sd.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    sd.add_argument("--profile", default="full", choices=["smoke", "class", "full"])
    sd.add_argument("--only", nargs="*", default=None,
                    help="notebook name prefixes (default: 00-09, the synthetic world and the report)")
    sd.add_argument("--kernel", default="pedphone")
    sd.add_argument("--threads", type=int, default=None,
                    help="torch CPU threads in the notebooks that take them (1 when other jobs share the cores)")
    sd.add_argument("--aggregate-only", action="store_true",
                    help="judge the claims over the seeds already run, running nothing")

    e = sub.add_parser("evaluate", help="train the pipeline on one dataset, evaluate on another")
    e.add_argument("--train", required=True, help="DATASET spec, e.g. stanford40:ROOT or pedphone:DIR")
    e.add_argument("--test", required=True)
    e.add_argument("--classes", nargs="*", default=None,
                   help="classes of both sets (name or name=activity; 'all': every class of the root, "
                        "the unmapped ones as none)")
    e.add_argument("--test-classes", nargs="*", default=None,
                   help="classes of the test set (default: --classes; 'default': the root's eight phone-question "
                        "classes, e.g. with --classes all)")
    e.add_argument("--max-others", type=int, default=None,
                   help="at most this many training photos of classes outside the test set (a seeded choice "
                        "spread over their classes; default all)")
    e.add_argument("--landmarks", dest="landmarks", action="store_true", default=None,
                   help="the landmark cue beside the paper's (beyond the paper; default: on where installed)")
    e.add_argument("--no-landmarks", dest="landmarks", action="store_false",
                   help="the paper's cues only")
    e.add_argument("--out", default=None)
    e.add_argument("--seed", type=int, default=0)

    # applying a trained model: fit once, predict on photos, folders and videos
    f = sub.add_parser("fit", help="train the single-frame pipeline on a dataset and save one model bundle")
    f.add_argument("--train", required=True, help="DATASET spec: pedphone:DIR or stanford40:ROOT")
    f.add_argument("--out", required=True, help="model bundle folder to write (new or empty)")
    f.add_argument("--overwrite", action="store_true", help="replace the bundle already in --out")
    f.add_argument("--profile", default=None, choices=["smoke", "class", "full"],
                   help="training settings (default: those of the synthetic networks found, full before smoke)")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--landmarks", dest="landmarks", action="store_true", default=None,
                   help="photos: put the landmark cue in the bundle (beyond the paper; default: where installed)")
    f.add_argument("--no-landmarks", dest="landmarks", action="store_false", help="the paper's cues only")
    p = sub.add_parser("predict", help="apply a model bundle to images, folders and videos")
    p.add_argument("--model", required=True, help="model bundle folder written by `fit`")
    p.add_argument("inputs", nargs="+", help="image files, video files or folders")
    p.add_argument("--out", required=True, help="folder for predictions.jsonl and the annotated copies (new or empty)")
    p.add_argument("--overwrite", action="store_true", help="replace the predict output already in --out")
    p.add_argument("--keep-partial", action="store_true",
                   help="keep the records of a video that fails part-way (default: none of its records)")
    p.add_argument("--boxes", default=None, help="person boxes (JSON or CSV) instead of the detector")
    p.add_argument("--budget", type=int, default=3, help="video: pose-network runs per frame (scheduling)")
    p.add_argument("--test-scales", type=float, nargs="+", default=[1.0],
                   help="video: framings per pose measurement, factors of the network's pad (default: one)")
    p.add_argument("--detect-every", type=int, default=10, help="video: run the detector every n frames")
    p.add_argument("--esvm-every", type=int, default=50, help="video: exemplar SVMs per track every n frames")
    p.add_argument("--detector-lag", type=int, default=5,
                   help="video: the detector runs in a second thread, its boxes used n frames later (0: in step)")
    p.add_argument("--min-height", type=float, default=64.0, help="smallest pedestrian (px) the detector looks for")
    p.add_argument("--threads", type=int, default=None, help="CPU threads for the networks (default: torch's)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    st = sub.add_parser("student", help="write the student copies of the notebooks and their README (the lab profile, "
                                        "no solutions, empty predictions)")
    st.add_argument("--out", default=None, help="output folder (default: build/student)")
    st.add_argument("--overwrite", action="store_true",
                    help="replace copies changed since they were written (a student's work)")
    st.add_argument("--profile", default="class", choices=["smoke", "class", "full"],
                    help="every copy's default profile (full where the students unpack a lab pack of it)")
    gr = sub.add_parser("grade", help="score filled-in, executed student copies: predictions and written answers")
    gr.add_argument("paths", nargs="+", help="notebooks (.ipynb) or folders of them")
    gr.add_argument("--json", default=None, help="also write the scores to this JSON file")
    lp = sub.add_parser("lab-pack", help="pack a run's trained networks and stage files (and its data) into one zip, "
                                         "for a lab to unpack instead of training")
    lp.add_argument("--profile", default="full", choices=["smoke", "class", "full"])
    lp.add_argument("--seed", type=int, default=0)
    lp.add_argument("--out", required=True, help="the pack to write (.zip)")
    lp.add_argument("--no-data", action="store_true",
                    help="leave the synthetic corpora out (notebook 00 then generates them, a few minutes)")
    lp.add_argument("--overwrite", action="store_true", help="replace the pack already at --out")
    lu = sub.add_parser("lab-unpack", help="check a lab pack and place its files under the data folder")
    lu.add_argument("pack", help="the .zip written by lab-pack")
    lu.add_argument("--overwrite", action="store_true",
                    help="replace files of the data folder that differ from the pack's (by default nothing is placed)")

    # Set-up runs before the dependencies exist: its module uses the standard library only,
    # and every other command imports its own modules only once it is chosen.
    from .install import add_arguments as add_setup_arguments

    add_setup_arguments(sub.add_parser("setup", help="create .venv: pinned packages, this package, Jupyter kernel"))

    args = ap.parse_args(argv)
    if args.cmd == "setup":
        # imported when the command runs (see the module docstring)
        from .install import setup_cli

        return setup_cli(args)
    if args.cmd == "generate" and args.scene:
        # imported when the command runs (see the module docstring)
        from .data.scene import generate_scene

        generate_scene(profile=args.profile, seed=args.seed, out=args.out, workers=args.workers,
                       n_people=args.people, n_frames=args.frames)
        return 0
    if args.cmd == "fit":
        # imported when the command runs (see the module docstring)
        from .apply.model import fit_cli

        return fit_cli(args)
    if args.cmd == "predict":
        # imported when the command runs (see the module docstring)
        from .apply.predict import predict_cli

        return predict_cli(args)
    if args.cmd == "generate":
        # imported when the command runs (see the module docstring)
        from .data.synthetic import generate_all
        from .io import OutputDirError

        try:
            generate_all(profile=args.profile, seed=args.seed, out=args.out, workers=args.workers)
        except OutputDirError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    elif args.cmd == "reproduce":
        # imported when the command runs (see the module docstring)
        from .runner import NotebookFailed, reproduce

        try:
            reproduce(profile=args.profile, seed=args.seed, only=args.only, kernel=args.kernel,
                      threads=args.threads)
        except NotebookFailed as err:
            print(f"error: {err}", file=sys.stderr)
            return 1
    elif args.cmd == "seeds":
        # imported when the command runs (see the module docstring)
        from .paths import seeds_dir
        from .runner import NotebookFailed, aggregate_seeds, reproduce_seeds, writing_reports

        # a seeds run, like make reports, writes the committed reports (reports/seeds/)
        with writing_reports():
            try:
                if args.aggregate_only:
                    aggregate_seeds(seeds_dir(args.profile))
                else:
                    reproduce_seeds(args.seeds, profile=args.profile, kernel=args.kernel, only=args.only,
                                    threads=args.threads)
            except (NotebookFailed, FileNotFoundError) as err:
                print(f"error: {err}", file=sys.stderr)
                return 1
            print(f"claims over the seeds: {seeds_dir(args.profile) / 'claims.md'}")
    elif args.cmd == "student":
        # imported when the command runs (see the module docstring)
        from .io import OutputDirError
        from .student import DEFAULT_OUT, NotebookFormatError, write_student_copies

        try:
            written = write_student_copies(out=args.out or DEFAULT_OUT, profile=args.profile,
                                           overwrite=args.overwrite)
        except (NotebookFormatError, OutputDirError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
        print(f"wrote {len(written)} student notebooks and README.md to "
              f"{written[0].parent if written else args.out}")
    elif args.cmd == "grade":
        # imported when the command runs (see the module docstring)
        from .student.grading import grade_cli

        return grade_cli(args)
    elif args.cmd == "evaluate":
        # imported when the command runs (see the module docstring)
        from .evaluate import evaluate_cli

        return evaluate_cli(args)
    elif args.cmd in ("lab-pack", "lab-unpack"):
        # imported when the command runs (see the module docstring)
        from .labpack import pack_cli, unpack_cli

        return pack_cli(args) if args.cmd == "lab-pack" else unpack_cli(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
