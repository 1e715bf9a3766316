"""``infer_spec`` per environment: the group it finds, the maps, the simulator's errors, the time.

    .venv/bin/python benchmarks/infer_spec.py [--seeds 3] [--envs Swimmer-v5,Ant-v5] [--json OUT]

Each environment is inferred from scratch (no built-in spec read: the default candidates, D8 for
a planar model or a 2-D effector, the 48 signed permutations in 3-D) with seeds 0..N-1, each
call in a fresh process (``python -c``), so the time includes making the env but not the
``import torchsym`` before it. Reported per env: the group (and whether every seed found the
same one), the kept elements with their verdict and their largest one-step and horizon errors
over the seeds, how the joints map for the first kept non-identity element, why the other
candidates were dropped (the distinct reasons, counted), and the time of a call (median and
max over seeds). FetchPush is inferred about its gripper's reset position (``origin=``), the
point its workspace group fixes; the built-in specs' groups are compared where they exist.
"""

from __future__ import annotations

import argparse
import collections
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENVS = ["CartPole-v1", "InvertedPendulum-v5", "Reacher-v5", "FetchPush-v4", "InvertedDoublePendulum-v5",
        "Swimmer-v5", "Ant-v5", "HalfCheetah-v5", "Hopper-v5"]

_CALL = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
import torchsym
from torchsym.envs import infer_spec, make_env
env_id, seed = sys.argv[1], int(sys.argv[2])
origin = None
if env_id.startswith("Fetch"):
    env = make_env(env_id); env.reset(seed=0); origin = env.unwrapped.initial_gripper_xpos.tolist(); env.close()
t = time.perf_counter()
r = infer_spec(env_id, seed=seed, origin=origin, progress=False)
wall = time.perf_counter() - t
builtin = None
try:
    from torchsym.envs import get_spec
    builtin = get_spec(env_id).default_group() == r.group
except ValueError:
    pass
print(json.dumps({"result": r.to_dict(), "wall": wall, "same_as_builtin": builtin}))
"""


def run(env_id: str, seed: int) -> dict:
    out = subprocess.run([sys.executable, "-c", _CALL, env_id, str(seed)], cwd=ROOT, capture_output=True,
                         text=True, timeout=1200, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{env_id} seed {seed} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def summarise(env_id: str, runs: list[dict]) -> dict:
    groups = [r["result"]["group"]["name"] for r in runs]
    kept = collections.defaultdict(list)
    reasons = collections.Counter()
    pairs = ""
    for r in runs:
        for e in r["result"]["elements"]:
            if e["kept"]:
                kept[e["label"]].append(e)
                if not pairs and e["label"] != "identity":
                    pairs = "; ".join(e["pairs"])
            elif r is runs[0]:
                reasons[e["reason"].split(" (")[0]] += 1
    rows = []
    for label, es in kept.items():
        if label == "identity":
            continue
        statuses = sorted({e["status"] for e in es})
        rows.append({"element": label, "status": "/".join(statuses), "seeds": len(es),
                     "one_step": max(e["one_step_error"] for e in es), "max": max(e["max_error"] for e in es)})
    walls = [r["wall"] for r in runs]
    return {"env_id": env_id, "groups": groups, "same_group": len(set(groups)) == 1,
            "same_as_builtin": runs[0]["same_as_builtin"], "kept": rows, "pairs": pairs,
            "dropped": dict(reasons), "seconds_median": statistics.median(walls), "seconds_max": max(walls)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--envs", default=",".join(ENVS))
    ap.add_argument("--json", default=None, help="write the summaries here")
    args = ap.parse_args(argv)
    out = []
    for env_id in args.envs.split(","):
        t = time.perf_counter()
        s = summarise(env_id, [run(env_id, seed) for seed in range(args.seeds)])
        out.append(s)
        by_status = collections.defaultdict(list)
        for k in s["kept"]:
            by_status[k["status"]].append(k)
        kept = "; ".join(
            (ks[0]["element"] if len(ks) == 1 else f"{len(ks)} elements") + f" {status} (1-step "
            f"{max(k['one_step'] for k in ks):.1e}, horizon {max(k['max'] for k in ks):.1e})"
            for status, ks in by_status.items()) or "identity only"
        dropped = "; ".join(f"{n} x {why}" for why, n in sorted(s["dropped"].items(), key=lambda kv: -kv[1]))
        builtin = "" if s["same_as_builtin"] is None else f"; built-in spec's group: {'same' if s['same_as_builtin'] else 'DIFFERENT'}"
        print(f"| {env_id} | {s['groups'][0]}{'' if s['same_group'] else ' (seeds differ: ' + ', '.join(s['groups']) + ')'}"
              f"{builtin} | {kept} | {s['pairs'] or '-'} | {dropped or '-'} | {s['seconds_median']:.1f} / "
              f"{s['seconds_max']:.1f} |", flush=True)
        print(f"  ({env_id}: {time.perf_counter() - t:.0f} s for {args.seeds} seeds)", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
