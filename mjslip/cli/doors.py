"""``mjslip estimator train|eval`` and ``mjslip controller identify|eval``: fit the doors'
trained entries on sweeps, and score them."""

from __future__ import annotations

import mjslip.cli.options as options
from mjslip import progress
from mjslip.errors import UserError


def cmd_estimator(args) -> dict:
    from mjslip.lab import training
    if args.action == "train":
        if not args.out:
            raise UserError("estimator train: --out DIR is required")
        return training.train(args.name, args.sweeps, args.out, args.scenarios, args.seed,
                              args.no_mu, args.hidden, args.restarts, args.stride,
                              args.cut_manoeuvres, args.vehicle)
    return training.evaluate(args.name, args.sweeps, args.scenarios, args.vehicle)


def estimator_text(result: dict, args) -> str:
    if args.action == "train":
        scores = result.get("scores", {})
        if "val" not in scores:  # one score table per network (narx-slip: per wheel)
            scores = {f"{k} val": v["val"] for k, v in scores.items()}
        return (f"trained {result['estimator']} on {result['rows']} rows in "
                f"{result['train_time_s']:.1f} s ({result['epochs']} epochs): "
                + ", ".join(f"{k} R {v['r']:.4f}" for k, v in scores.items())
                + f"; model in {result['model']}")
    outs = list(result["rmse_units"])
    lines = [f"{'episode':44s} {'vehicle':10s} {'noise':8s} "
             + " ".join(f"{o:>22s}" for o in outs)]
    for row in result["episodes"]:
        lines.append(f"{row['episode']:44s} {row['vehicle']:10s} {row['noise']:8s} "
                     + " ".join(f"{row[o]:22.4f}" for o in outs))
    for group in result["summary"]:
        where = f"{group['vehicle']:10s} {group['noise']:8s}"
        for stat, label in (("median", "median"), ("max", "worst")):
            lines.append(f"{label + ' of ' + str(group['episodes']):44s} {where} "
                         + " ".join(f"{group[o][stat]:22.4f}" for o in outs))
    for row in result["skipped"]:
        lines.append(f"skipped {row['episode']} ({row['vehicle']}, {row['noise']}): "
                     f"{row['reason']}")
    lines.append("RMSE units: " + ", ".join(f"{o} {u}" for o, u in result["rmse_units"].items()))
    return "\n".join(lines)


def cmd_controller(args) -> dict:
    if args.action == "identify":
        return _identify(args)
    from mjslip import controllers
    from mjslip.lab.slip_control import evaluate
    from mjslip.protocols import scenario
    mus, speeds = args.mu or [None], args.speed or [None]
    controllers.REGISTRY.get(args.name, "controller")
    for name in args.inputs:  # every bad argument fails before any run
        for speed in speeds:
            for mu in mus:
                scenario.load(name, speed_kmh=speed, mu=mu, vehicle=args.vehicle)
    result = evaluate.evaluate(args.name, args.inputs, mus, args.seeds, args.vehicle,
                               args.estimator, speeds, args.out, **options.job_options(args))
    for row in result["runs"]:
        if row["error"]:
            progress.line(f"{row['scenario']} {row['speed_kmh']:g} km/h mu {row['mu']:g} "
                            f"seed {row['seed']}: failed: {row['error']}")
    return result


def _identify(args) -> dict:
    from mjslip.controllers.car_loops import DEFAULT_ESTIMATOR
    if not args.out:
        raise UserError("controller identify: --out DIR is required")
    if args.name == "narma-esc":  # the yaw-moment model from random-yaw sweeps
        from mjslip.lab import yaw_moment
        horizon = args.horizon or [1]
        if len(horizon) != 1:
            raise UserError(f"--horizon {','.join(map(str, horizon))}: narma-esc takes one d")
        return yaw_moment.identify_to(args.out, args.inputs, args.vehicle or "seed000",
                                      horizon[0], args.seed, args.validate or [])
    if args.name != "narma-l2":
        raise UserError(f"controller identify {args.name}: only narma-l2 and narma-esc "
                        "are identified (pid is tuned by hand: controllers/pid.py)")
    from mjslip.lab.slip_control import identify
    unknown = sorted(set(args.loops) - set(identify.LOOPS))
    if unknown:
        raise UserError(f"--loops: unknown {', '.join(unknown)}; allowed: "
                        f"{', '.join(identify.LOOPS)}")
    return identify.identify_all(args.inputs, args.out, args.vehicle or "seed000",
                                 args.estimator or DEFAULT_ESTIMATOR, args.seed, args.loops,
                                 horizons=tuple(args.horizon or identify.HORIZONS))


def _loop_lines(loop: str, r: dict) -> list[str]:
    """A slip loop's identification, and each horizon its closed loop scored."""
    lines = [f"{loop:9s} d={r['d']}: validation R {r['val_r']:.5f}, MSE "
             f"{r['val_mse_plant']:.3g}, {r['samples']} samples, best epoch "
             f"{r['best_epoch']} of {r['epochs']}"]
    for h in r.get("horizon_choice", []):
        objective = "over the lock limit" if h["objective"] is None else f"{h['objective']:.4f}"
        lines.append(f"{'':9s} closed loop at d={h['d']}: objective {objective}, longest "
                     f"lock {h['max_wheel_locked_s']:g} s")
    return lines


def controller_text(result: dict, args) -> str:
    if args.action == "identify" and args.name == "narma-esc":
        lines = [f"yaw-moment d={(args.horizon or [1])[0]}: split validation R "
                 f"{result['val_r']:.5f}, "
                 f"{result['samples']} samples, best epoch {result['best_epoch']} of "
                 f"{result['epochs']}"]
        if args.validate:
            v = result["validation"]
            lines.append(f"on {', '.join(args.validate)}: {v['d']}-step RMS error "
                         f"{v['rms_error_radps']:.4f} rad/s, R levels {v['r_levels']:.5f}, "
                         f"R increments {v['r_increments']:.4f} ({v['samples']} samples)")
        return "\n".join(lines + [f"wrote {args.out}"])
    if args.action == "identify":
        return "\n".join([line for loop, r in result.items() for line in _loop_lines(loop, r)]
                         + [f"wrote {args.out}"])
    from mjslip.lab.slip_control import evaluate
    cols = evaluate.COLUMNS
    lines = [f"controller {result['controller']}, estimator {result['estimator']}; median "
             "[min, max] over seeds",
             f"{'scenario':24s} {'km/h':>5s} {'mu':>4s} " + " ".join(f"{c:>28s}" for c in cols)]
    for e in result["summary"]:
        cells = [f"{e[c]['median']:.4g} [{e[c]['min']:.3g}, {e[c]['max']:.3g}]"
                 if e[c]["median"] is not None else "-" for c in cols]
        lines.append(f"{e['scenario']:24s} {e['speed_kmh']:5g} {e['mu']:4g} "
                     + " ".join(f"{x:>28s}" for x in cells))
    return "\n".join(lines)


def add_parsers(sub) -> None:
    p = sub.add_parser("estimator", help="train a trained estimator on sweeps, or score one",
                       description="train: fit a registered estimator on sweep directories and "
                                   "write a model directory; eval: RMSE of an estimator (name "
                                   "or model directory) per episode of sweep directories.")
    p.add_argument("action", choices=("train", "eval"),
                   help="train a model directory, or score an estimator")
    p.add_argument("name", help="registered estimator (train), or name or model directory (eval)")
    p.add_argument("sweeps", nargs="+", metavar="SWEEP", help="sweep directories")
    options.out_dir(p, "model directory to write (train; new or empty)")
    options.add_list(p, "--scenarios", metavar="A,B", help="only these scenarios' episodes")
    options.seed(p, "split and initial weights (train)")
    p.add_argument("--no-mu", action="store_true", help="train without the sensor_mu input")
    p.add_argument("--hidden", type=options.integer(1),
                   help="hidden units (default: the estimator's)")
    p.add_argument("--restarts", type=options.integer(1), default=1,
                   help="LM restarts, best validation kept")
    p.add_argument("--stride", type=options.integer(1),
                   help="use every N-th tick (default: the estimator's)")
    p.add_argument("--cut-manoeuvres", action="store_true",
                   help="cut manoeuvre episodes to the manoeuvre, as seed 001's protocol does")
    options.vehicle(p)
    options.output(p)
    p.set_defaults(func=cmd_estimator, text=estimator_text)

    p = sub.add_parser("controller", help="identify the NARMA-L2 loops on sweeps, or score a "
                                          "controller on scenarios",
                       description="identify: NARMA-L2 models of the slip loops from "
                                   "identification sweeps (random-slip on "
                                   "straight-accel-low-mu for traction, on straight-braking "
                                   "for braking), each at every --horizon d, the one its "
                                   "closed loop scores best kept, written to --out DIR/LOOP/; "
                                   "eval: a registered controller's slip-control scores on "
                                   "scenarios, per mu, median and spread over seeds. "
                                   + options.LIST_SYNTAX)
    p.add_argument("action", choices=("identify", "eval"),
                   help="identify the NARMA-L2 loops, or score a controller")
    p.add_argument("name", help="narma-l2 or narma-esc (identify: its yaw-moment model from "
                                "random-yaw sweeps), or a registered controller (eval)")
    p.add_argument("inputs", nargs="+", metavar="SWEEP|SCENARIO",
                   help="identify: sweep directories; eval: scenarios")
    options.out_dir(p, "identify: directory to write (one model directory per loop); eval: "
                       "the episodes' directory, as a sweep's (rerunning with the same DIR "
                       "resumes; default: a temporary one)")
    options.job(p, out=False)  # eval's
    options.add_list(p, "--loops", default=["traction", "braking"], metavar="LOOP,...",
                     help="identify: loops (traction, braking; default both)")
    p.add_argument("--estimator", help="identify: the slip feedback (default: narma-l2's, "
                                       "default); eval: "
                                       "the run's estimator (default: the controller's own)")
    options.scenario_axes(p, speeds="--speed")
    options.seed(p, "identify: split and initial weights")
    p.add_argument("--horizon", type=options.integer_list(1, 8, "horizons"),
                   action=options.Flatten, metavar="D[,D...]",
                   help="identify: the model's d, ticks ahead (narma-esc: one, default 1); "
                        "narma-l2: each loop is identified at each d and the one its closed "
                        "loop scores best on its tuning protocol is kept (default 1,2)")
    options.add_list(p, "--validate", metavar="SWEEP,...",
                     help="identify narma-esc: sweeps to score the model on (d-step RMS error, "
                          "R on levels and increments)")
    options.vehicle(p)
    options.output(p)
    p.set_defaults(func=cmd_controller, text=controller_text)
