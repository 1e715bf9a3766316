"""The ``torchsym`` command line."""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

__all__ = ["main"]


class CLIError(SystemExit):
    """A usage or input error: ``main`` prints ``torchsym: error: <message>`` and exits with 2."""

    def __init__(self, message: str):
        super().__init__(2)
        self.message = message

    def __str__(self) -> str:
        return self.message


def _readable_file(path: str, what: str) -> Path:
    p = Path(path)
    if not p.exists():
        raise CLIError(f"no such file: {path}")
    if p.is_dir():
        raise CLIError(f"{what} must be a file, got the directory {path}")
    return p


def _load_points(path: str):
    import numpy as np
    import torch

    p = _readable_file(path, "the points")
    if p.suffix not in (".npy", ".pt"):
        raise CLIError(f"points file must end in .npy or .pt, got {path}")
    try:
        obj = np.load(p, allow_pickle=False) if p.suffix == ".npy" else torch.load(p, map_location="cpu",
                                                                                    weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any failure to read is the same answer: not a points file
        first = (str(exc).strip().splitlines() or [""])[0]  # torch's messages run over many lines
        first = first.split(". ")[0][:120]  # ... and its first line over several sentences
        reason = f"{type(exc).__name__}: {first}" if first else f"{type(exc).__name__} (empty or truncated file)"
        raise CLIError(f"cannot read {path} as a {p.suffix} array: {reason}") from None
    if not isinstance(obj, (torch.Tensor, np.ndarray)):
        raise CLIError(f"{path} does not hold a tensor")
    return obj


def _is_points_file(target: str) -> bool:
    return target.endswith((".npy", ".pt")) or Path(target).exists()


def _parse_centre(text: str):
    """``--centre``: ``auto``, ``origin`` or comma-separated coordinates."""
    if text in ("auto", "origin"):
        return "auto" if text == "auto" else None
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise CLIError(f"--centre must be auto, origin or comma-separated numbers (e.g. 0.5,-1), got {text!r}") from None


def _discover(args) -> int:
    from . import discover
    from .datasets import demo_points

    if args.demo is not None and args.target is not None:
        raise CLIError("give either ENV_ID / POINTS or --demo, not both")
    many = args.all_envs or args.envs is not None
    if many and (args.demo is not None or args.target is not None):
        raise CLIError("--all-envs / --envs run many envs: give no ENV_ID / POINTS or --demo beside them")
    if not many and (args.seeds is not None or args.backend != "local" or args.address is not None or args.jobs != 2):
        raise CLIError("--seeds, --jobs, --backend and --address are for a sweep (--all-envs or --envs)")
    out = _check_out(args)
    if args.buffer_size is not None and args.buffer_size < 4:
        raise CLIError(f"--buffer-size must be an integer >= 4, got {args.buffer_size}")
    kwargs = dict(method=args.method, epsilon=args.epsilon, threshold=args.threshold, num_tests=args.num_tests,
                  seed=args.seed, device=args.device, split=args.split)
    if args.centre is not None:
        kwargs["centre"] = _parse_centre(args.centre)
    if many:
        return _discover_envs(args, kwargs, out)
    try:
        if args.demo is not None:
            n = 2000 if args.buffer_size is None else args.buffer_size
            target, source = demo_points(args.demo, n, seed=args.seed), f"built-in demo {args.demo!r} ({n} points)"
        elif args.target is not None and _is_points_file(args.target):
            if args.buffer_size is not None:
                raise CLIError("--buffer-size applies to an env id or --demo, not to a points file")
            target, source = _load_points(args.target), args.target
        else:
            env_id = args.target or "Reacher-v5"
            n = 1000 if args.buffer_size is None else args.buffer_size
            target, source = env_id, f"{env_id}: {n} end-effector points ({args.source})"
            kwargs.update(buffer_size=n, source=args.source, progress=not args.quiet)
        report = discover(target, **kwargs)
    except (ValueError, TypeError, ImportError) as exc:
        raise CLIError(f"{exc}")
    print(f"source: {source}")
    print(report)
    if report.warning:
        print(f"torchsym: warning: {report.warning}", file=sys.stderr)
    if out is not None:
        _write_outputs(report, out)
    return 0


def _discover_envs(args, kwargs: dict, out: Path | None) -> int:
    """``discover --all-envs`` / ``--envs``: every env and seed in parallel, one report each."""
    from .discovery.survey import discover_envs

    if args.seed != 0:
        raise CLIError("a sweep runs seeds 0 .. N-1: give --seeds N, not --seed")
    del kwargs["seed"]
    envs = None if args.all_envs else [e for e in args.envs.split(",") if e]
    kwargs.update(buffer_size=args.buffer_size, source=args.source)
    try:
        survey = discover_envs(envs, 1 if args.seeds is None else args.seeds, backend=args.backend, jobs=args.jobs,
                               address=args.address, imports=args.imports, progress=not args.quiet, **kwargs)
    except (ValueError, TypeError, ImportError) as exc:
        raise CLIError(f"{exc}")
    print(survey)
    if out is not None:
        survey.save(out)
        print(f"wrote {len(survey.reports)} report(s) and summary.md / summary.json into {out}")
    return 1 if survey.errors else 0


_SCRATCH = ".tmp-torchsym-"  # the scratch folder's prefix inside --out


def _write_together(out: Path, writers: dict) -> None:
    """Call ``writers[name](path)`` for each file inside a scratch folder, then move them all into
    ``out``, so an interruption leaves either every file or none."""
    import os
    import tempfile

    out.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(dir=out, prefix=_SCRATCH))
    try:
        for name, write in writers.items():
            write(scratch / name)
        for name in writers:
            os.replace(scratch / name, out / name)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print("wrote " + ", ".join(str(out / name) for name in writers))


def _write_outputs(report, out: Path) -> None:
    """report.json, group.json and report.png, all or none."""
    _write_together(out, {"report.json": report.save, "group.json": report.group.save,
                          "report.png": report.plot})


def _check_out(args) -> Path | None:
    """The output folder, checked before any work: a folder (or creatable), writable, and empty
    unless ``--force``."""
    import os
    import tempfile

    out = Path(args.out) if args.out else None
    if out is None:
        return None
    if out.exists() and not out.is_dir():
        raise CLIError(f"--out {out} is a file, not a folder")
    if out.exists():
        for stale in out.glob(f"{_SCRATCH}*"):  # a run killed while writing left its scratch folder
            if stale.is_dir():
                shutil.rmtree(stale, ignore_errors=True)
    if out.exists() and any(out.iterdir()) and not args.force:
        raise CLIError(f"--out {out} exists and is not empty (use --force to overwrite)")
    existing = out if out.exists() else next((p for p in out.parents if p.exists()), Path("."))
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CLIError(f"--out {out} is not writable ({existing} does not let this user write)")
    try:  # the real test: permissions can say yes on a read-only file system
        tempfile.TemporaryFile(dir=existing).close()
    except OSError as exc:
        raise CLIError(f"--out {out} is not writable: {exc.strerror}") from None
    return out


def _verify_group(args):
    from . import Group, discover
    from .envs.specs import get_spec

    if args.group == "default":
        return get_spec(args.env_id).default_group(), "the spec's default group"
    if args.group == "discover":
        report = discover(args.env_id, source=args.source, seed=args.seed, progress=not args.quiet)
        group = report.group
        how = f"discovered ({args.source} buffer): {group.name}"
        if not group.is_finite:
            group = group.discretize(args.discretize)
            how += f", discretised to {group.name}"
        return group, how
    if not Path(args.group).exists():
        raise CLIError(f"--group must be default, discover or a group.json file; no such file: {args.group}")
    path = _readable_file(args.group, "--group")
    group = Group.load(path)
    if not group.is_finite:
        group = group.discretize(args.discretize)
    return group, f"loaded from {path}: {group.name}"


def _verify(args) -> int:
    from .envs.verify import verify

    out = _check_out(args)
    try:
        spec = _spec_arg(args.spec) if args.spec != "infer" else None
        if args.spec == "infer":
            from .envs.inference import infer_spec

            spec = infer_spec(args.env_id, seed=args.seed, progress=not args.quiet).spec
        if spec is not None and args.group == "default":
            group, how = spec.default_group(), f"the given spec's group: {spec.default_group().name}"
        else:
            group, how = _verify_group(args)
        report = verify(args.env_id, group, spec=spec, num_states=args.states, horizon=args.horizon,
                        seed=args.seed, progress=not args.quiet)
    except (ValueError, TypeError, ImportError) as exc:
        raise CLIError(f"{exc}")
    print(f"group: {how}")
    print(report)
    if out is not None:
        _write_together(out, {"verify.json": report.save, "verify.png": report.plot})
    return 0 if report.passed else 1


def _spec_arg(value):
    """``--spec``: ``None`` (the registered spec), ``infer``, or a spec.json from ``infer-spec --out``."""
    if value is None or value == "infer":
        return value
    from .envs.inference import SpecInference

    return SpecInference.load(_readable_file(value, "--spec")).spec


def _infer_spec(args) -> int:
    from .envs.inference import infer_spec

    out = _check_out(args)
    origin = None
    if args.origin is not None:
        try:
            origin = [float(v) for v in args.origin.split(",")]
        except ValueError:
            raise CLIError(f"--origin must be comma-separated numbers, got {args.origin!r}") from None
        if len(origin) != 3:
            raise CLIError(f"--origin needs the 3 world coordinates of the fixed point, got {args.origin!r}")
    try:
        group = None
        if args.group is not None:
            group, _ = _verify_group(args)
        result = infer_spec(args.env_id, group, num_states=args.states, horizon=args.horizon,
                            origin=origin, seed=args.seed, progress=not args.quiet)
    except (ValueError, TypeError, ImportError) as exc:
        raise CLIError(f"{exc}")
    print(result)
    if out is not None:
        _write_together(out, {"spec.json": result.save})  # SpecInference.load(path).register() uses it
    return 0


def _train(args) -> int:
    from .rl import train

    out = Path(args.out) if args.out else None  # train() refuses a used folder itself
    try:
        group = None
        if args.group == "discover":
            group = "discover"
        elif args.group is not None:
            from . import Group

            if not Path(args.group).exists():
                raise CLIError(f"no such group file: {args.group}")
            group = Group.load(_readable_file(args.group, "--group"))
            if not group.is_finite and args.agent != "canonical":  # a frame can use it as it is
                group = group.discretize(args.discretize)
        spec = _spec_arg(args.spec)
        result = train(args.env_id, args.agent, steps=args.steps, seed=args.seed, out=out,
                       group=group, eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                       progress=not args.quiet, spec=spec)
    except (ValueError, TypeError, ImportError) as exc:
        raise CLIError(f"{exc}")
    print(f"{args.env_id} {args.agent} seed {args.seed}: {args.steps} steps, "
          f"final evaluation return {result.eval_returns[-1]:.2f}, mean over the run "
          f"{result.auc():.2f}, {result.ms_per_step:.2f} ms per step")
    if out is not None:
        print(f"wrote {out / 'log.csv'} and {out / 'config.json'}")
    return 0


def _simulator_options(p, files: str) -> None:
    """The options of the commands that check maps on the simulator (verify, infer-spec)."""
    p.add_argument("--states", type=int, default=32, help="sampled start states of the check (default 32)")
    p.add_argument("--horizon", type=int, default=10, help="steps per rollout (default 10)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("--out", default=None, help=f"folder to write {files} into")
    p.add_argument("--force", action="store_true", help="allow writing into a non-empty --out folder")


def build_parser() -> argparse.ArgumentParser:
    from .datasets import DEMOS
    from .discovery.calibration import SPLITS

    ap = argparse.ArgumentParser(prog="torchsym", description="Discover symmetries; build equivariant networks.")
    ap.add_argument("--import", dest="imports", action="append", default=[], metavar="MODULE | FILE.py",
                    help="import a module (a dotted name or a .py file) before the command, e.g. one that "
                         "registers your environment, effector and spec; may be given more than once")
    sub = ap.add_subparsers(dest="command", required=True)
    d = sub.add_parser("discover", help="find the rotations and reflections that map a point buffer into itself")
    d.add_argument("target", nargs="?", default=None, metavar="ENV_ID | POINTS",
                   help="a gymnasium env id with an end-effector abstraction (Reacher-v5, "
                        "InvertedPendulum-v5, FetchPush-v4) or an (N, 2) / (N, 3) array saved as .npy "
                        "or .pt; default: Reacher-v5")
    d.add_argument("--demo", default=None, choices=sorted(DEMOS),
                   help="use a built-in point cloud with a known group instead (e.g. square, cube)")
    d.add_argument("--buffer-size", type=int, default=None,
                   help="buffer points to collect from the env (default 1000) or to draw for --demo (2000)")
    d.add_argument("--source", choices=("explore", "kinematics"), default="explore",
                   help="env buffer from the exploration actor (default) or from kinematic sampling")
    d.add_argument("--quiet", action="store_true", help="no progress bar while collecting")
    d.add_argument("--method", choices=("calibrated", "paper"), default="calibrated",
                   help="calibrated: no parameter to tune (default); paper: the paper's fixed epsilon and Delta")
    d.add_argument("--epsilon", type=float, default=None, help="tolerance (paper default 0.1)")
    d.add_argument("--threshold", type=float, default=None, help="acceptance threshold Delta (paper default 0.5)")
    d.add_argument("--num-tests", type=int, default=None, help="test points per candidate")
    d.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    d.add_argument("--split", choices=SPLITS, default=None,
                   help="calibrated mode: split the buffer into held-out halves at random (independent "
                        "points) or in blocks of consecutive rows (points along trajectories); default: "
                        "blocks for an explored env, random otherwise")
    d.add_argument("--centre", default=None, metavar="auto | origin | X,Y[,Z]",
                   help="the point the symmetries are about: estimated from the buffer (auto, the calibrated "
                        "default), the origin (the paper mode's default) or the given coordinates")
    d.add_argument("--device", default=None, help="torch device, e.g. cpu or cuda")
    sweep = d.add_argument_group("sweeps: many envs and seeds in parallel, one report each and a summary table")
    sweep.add_argument("--all-envs", action="store_true",
                       help="every env with a registered end-effector abstraction (with --import: yours too)")
    sweep.add_argument("--envs", default=None, metavar="ID,ID,...", help="these env ids")
    sweep.add_argument("--seeds", type=int, default=None, help="seeds 0 .. N-1 per env (default 1)")
    sweep.add_argument("--jobs", type=int, default=2, help="parallel jobs (default 2: processes, or the CPUs of "
                                                           "a local Ray runtime)")
    sweep.add_argument("--backend", choices=("local", "ray"), default="local",
                       help="local: a process pool; ray: each job a Ray task (pip install 'torchsym[ray]')")
    sweep.add_argument("--address", default=None, help="with --backend ray: the cluster to join (default: a local runtime)")
    d.add_argument("--out", default=None, help="folder to write report.json, group.json and report.png into (a "
                                               "sweep: ENV/seedK/report.json, group.json and summary.md)")
    d.add_argument("--force", action="store_true", help="allow writing into a non-empty --out folder")
    d.set_defaults(func=_discover)

    v = sub.add_parser("verify", help="check a group against the env's dynamics (exit status 1 if an element fails)",
                       description="Set the simulator to g.s, step with g.a, and compare with g.step(s, a) "
                                   "over a horizon, for every element g of the group.")
    v.add_argument("env_id", metavar="ENV_ID", help="CartPole-v1, InvertedPendulum-v5 or Reacher-v5")
    v.add_argument("--group", default="default",
                   help="default: the spec's group (the one discovery finds); discover: run discovery "
                        "now; or a group.json written by `torchsym discover --out`")
    v.add_argument("--source", choices=("explore", "kinematics"), default="explore",
                   help="buffer for --group discover (default explore)")
    v.add_argument("--spec", default=None, metavar="infer | SPEC.json",
                   help="the spec to check: infer it now, or a spec.json from `torchsym infer-spec --out`; "
                        "default: the registered spec")
    v.add_argument("--discretize", type=int, default=8,
                   help="a continuous group is replaced by this many rotations (and mirrors), "
                        "default 8 (the canonical agent keeps it continuous)")
    _simulator_options(v, "verify.json and verify.png")
    v.set_defaults(func=_verify)

    i = sub.add_parser("infer-spec", help="infer how the workspace symmetries act on an env's state, observation "
                                          "and action, from its simulator",
                       description="Try every candidate element (D8 for a planar model, the 48 signed "
                                   "permutations in 3-D, or --group), find its state, action and "
                                   "observation maps, check them on the simulator, and keep the largest "
                                   "subgroup that passes.")
    i.add_argument("env_id", metavar="ENV_ID", help="a MuJoCo env (Swimmer-v5, Ant-v5, ...) or CartPole-v1")
    i.add_argument("--group", default=None,
                   help="default: the candidates; discover: run discovery now; or a group.json")
    i.add_argument("--source", choices=("explore", "kinematics"), default="explore",
                   help="buffer for --group discover (default explore)")
    i.add_argument("--discretize", type=int, default=8,
                   help="a continuous --group is replaced by this many rotations (and mirrors), default 8")
    i.add_argument("--origin", default=None, metavar="X,Y,Z", help="the world point the symmetries fix (default 0)")
    _simulator_options(i, "spec.json")
    i.set_defaults(func=_infer_spec)

    t = sub.add_parser("train", help="train SAC (Box actions) or DQN (CartPole) with or without the symmetry",
                       description="One seeded run; the same hyper-parameters for every --agent.")
    t.add_argument("env_id", metavar="ENV_ID", help="InvertedPendulum-v5, CartPole-v1 or Reacher-v5")
    t.add_argument("--agent", choices=("equivariant", "plain", "augment", "canonical"), default="equivariant",
                   help="equivariant networks (default), plain MLPs, plain MLPs trained on "
                        "replay batches mapped by random group elements, or plain MLPs on "
                        "canonical observations (a frame of the group, continuous ones included)")
    t.add_argument("--steps", type=int, default=20_000, help="environment steps (default 20000)")
    t.add_argument("--seed", type=int, default=0, help="seed of the whole run (default 0)")
    t.add_argument("--group", default=None,
                   help="a group.json (from `torchsym discover --out`), or discover: run discovery on "
                        "the env (cached); default: the env spec's group")
    t.add_argument("--discretize", type=int, default=8,
                   help="a continuous group is replaced by this many rotations (and mirrors), "
                        "default 8 (the canonical agent keeps it continuous)")
    t.add_argument("--spec", default=None, metavar="infer | SPEC.json",
                   help="infer: the spec torchsym.envs.infer_spec finds from the simulator (cached); or a "
                        "spec.json written by `torchsym infer-spec --out`; default: the registered spec")
    t.add_argument("--eval-every", type=int, default=1000, help="steps between evaluations (default 1000)")
    t.add_argument("--eval-episodes", type=int, default=10, help="episodes per evaluation (default 10)")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument("--out", default=None, help="a new folder for log.csv (one row per evaluation) and config.json")
    t.set_defaults(func=_train)
    return ap


def _import(name: str) -> None:
    """Import a module by dotted name, or a ``.py`` file by path (its registrations then hold)."""
    from ._modules import import_module_or_file

    try:
        if name.endswith(".py"):
            _readable_file(name, "--import")
        import_module_or_file(name)
    except CLIError:
        raise
    except Exception as exc:  # noqa: BLE001 - whatever the user's module raises, as one line
        raise CLIError(f"--import {name} failed: {type(exc).__name__}: {exc}") from None


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        for name in args.imports:
            _import(name)
        return args.func(args)
    except CLIError as exc:
        print(f"torchsym: error: {exc.message}", file=sys.stderr)
        raise
    except KeyboardInterrupt:
        print("torchsym: interrupted", file=sys.stderr)
        raise SystemExit(130) from None


if __name__ == "__main__":
    sys.exit(main())
