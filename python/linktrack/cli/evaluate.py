"""`linktrack eval`: its argparse set-up and handler, over the library module linktrack.evaluation."""
from __future__ import annotations


from ..evaluation import BASELINES, baseline_prediction, evaluate, evaluate_poses, format_table, open_sequence, read_prediction, write_json, write_prediction


def run_cli(args) -> int:
    import time
    t0 = time.perf_counter()
    seq = open_sequence(args.sequence)
    if args.rerun or args.rerun_save:
        from ..rerun_view import RerunView
        RerunView.check_available()
    if args.baseline:
        if args.prediction:
            raise ValueError("give either PRED_DIR or --baseline, not both")
        poses, states = baseline_prediction(seq, args.baseline)
        if args.save_baseline:
            write_prediction(args.save_baseline, seq, poses, states)
            print(f"baseline '{args.baseline}' written to {args.save_baseline}")
        result = evaluate_poses(seq, poses, states, prediction=f"baseline:{args.baseline}")
    elif args.prediction:
        result = evaluate(seq, args.prediction, predicted_frames_only=args.predicted_frames_only)
        if args.rerun or args.rerun_save:
            poses, states = read_prediction(args.prediction, seq)
    else:
        raise ValueError("missing PRED_DIR (a tracking output folder) or --baseline MODE")
    print(f"sequence {seq.dir}: {result['frames']} frames, prediction {result['prediction']}")
    print(format_table(result))
    if args.json:
        write_json(result, args.json)
        print(f"figures written to {args.json}")
    if args.plots:
        from ..plots import write_report
        print(f"plots and report written to {write_report(result, args.plots)}")
    if args.rerun or args.rerun_save:
        from ..rerun_view import log_evaluation
        log_evaluation(seq, poses, states, spawn=args.rerun, save=args.rerun_save)
        if args.rerun_save:
            print(f"Rerun recording written to {args.rerun_save}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "eval", help="accuracy of a tracking output against a sequence's ground truth",
        description="Accuracy of a tracking output (a folder of <link>.txt TUM files of T_world_link, optionally "
                    "status.csv) against the sequence's ground truth: translation (mm), rotation (deg), axis "
                    "(deg, blind to roll), ADD (mm), success (ADD < 10% of the link's diameter), tip error (mm) "
                    "and missing poses, per link and over the arm, split by visibility (in view: at least half "
                    "of the link's vertices inside the image).")
    p.add_argument("sequence", metavar="SEQ_DIR", help="sequence folder (or its sequence.json)")
    p.add_argument("prediction", metavar="PRED_DIR", nargs="?", help="tracking output folder")
    p.add_argument("--baseline", choices=BASELINES,
                   help="evaluate a baseline instead of PRED_DIR: constant (keep the initial pose) or "
                        "hold_last_seen (true pose while in view, last seen while not)")
    p.add_argument("--save-baseline", metavar="DIR", help="with --baseline: also write it as a tracking output")
    p.add_argument("--predicted-frames-only", action="store_true",
                   help="judge only the frames the output has (default: every frame; absent ones are missing)")
    p.add_argument("--json", metavar="FILE", help="write every figure to a JSON file")
    p.add_argument("--rerun", action="store_true", help="show estimate and truth over time in the Rerun viewer")
    p.add_argument("--rerun-save", metavar="RRD", help="write that Rerun recording to an .rrd file")
    p.add_argument("--plots", metavar="DIR", help="write PNG plots of the errors over time and report.md")
    p.set_defaults(func=run_cli)
