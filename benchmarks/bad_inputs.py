"""Bad and extreme inputs to the public API and the CLI, and what each gives back.

    .venv/bin/python benchmarks/bad_inputs.py [--markdown]

Each case is run for real (API calls in this process, CLI calls as ``python -m torchsym`` in a
fresh one, in a scratch folder). A case passes when it gives a right answer or a clear error: a
``ValueError``/``TypeError`` at the API, a one-line ``torchsym: error: ...`` and exit status 2 at
the CLI (never a traceback). The table lists the answer or the message.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import torch

import torchsym
from torchsym.datasets import demo_points


def _api_cases():
    square = demo_points("square", 500, seed=0)
    pair = torch.tensor([[0.0, 1.0], [1.0, 0.0]]).repeat(50, 1)
    return [
        ("identical points", lambda: torchsym.discover(torch.ones(100, 2))),
        ("two distinct points repeated", lambda: torchsym.discover(pair)),
        ("cloud x 1e20", lambda: torchsym.discover(square.double() * 1e20)),
        ("cloud x 1e-20", lambda: torchsym.discover(square.double() * 1e-20)),
        ("paper mode at 1e30", lambda: torchsym.discover(square.double() * 1e30, method="paper")),
        ("NaN in the points", lambda: torchsym.discover(torch.full((10, 2), float("nan")))),
        ("points of shape (10, 4)", lambda: torchsym.discover(torch.zeros(10, 4))),
        ("seed=np.int64(3)", lambda: torchsym.discover(square, seed=np.int64(3))),
        ("seed=2**64", lambda: torchsym.discover(square, seed=2**64)),
        ("source='bogus'", lambda: torchsym.discover("Reacher-v5", source="bogus")),
        ("progress='yes'", lambda: torchsym.discover(square, progress="yes")),
        ("device='cuda' without CUDA", lambda: torchsym.discover(square, device="cuda")),
        ("buffer_size beside points", lambda: torchsym.discover(square, buffer_size=10)),
        ("InvertedPendulum-v5, buffer_size=4", lambda: torchsym.discover("InvertedPendulum-v5", buffer_size=4,
                                                                        progress=False)),
        ("collinear 2-D points", lambda: torchsym.discover(torch.stack([torch.linspace(-1, 1, 400),
                                                                        torch.zeros(400)], 1))),
        ("planar 3-D square (z = 0)", lambda: torchsym.discover(torch.cat([square, torch.zeros(500, 1)], 1))),
    ]


def _cli_cases(tmp: Path):
    (tmp / "empty.pt").write_bytes(b"")
    (tmp / "corrupt.pt").write_bytes(b"not a tensor file")
    (tmp / "a_folder").mkdir()
    (tmp / "a_file").write_text("x")
    (tmp / "group.json").write_text(json.dumps({"format": "torchsym.Group", "garbage": True}))
    return [
        ("an empty .pt", ["discover", str(tmp / "empty.pt")]),
        ("a corrupt .pt", ["discover", str(tmp / "corrupt.pt")]),
        ("a directory as the points", ["discover", str(tmp / "a_folder")]),
        ("--out that is a file", ["discover", "--demo", "square", "--out", str(tmp / "a_file")]),
        ("--buffer-size 0", ["discover", "Reacher-v5", "--buffer-size", "0"]),
        ("--buffer-size beside a points file", ["discover", str(tmp / "corrupt.pt"), "--buffer-size", "10"]),
        ("a corrupt --group file", ["verify", "Reacher-v5", "--group", str(tmp / "group.json")]),
        ("a directory as --group", ["verify", "Reacher-v5", "--group", str(tmp / "a_folder")]),
        ("a too-small demo buffer", ["discover", "--demo", "square", "--buffer-size", "150"]),
    ]


def _api_row(name, call):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            report = call()
        except (ValueError, TypeError) as exc:
            return name, "clear error", f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
        except Exception as exc:  # noqa: BLE001 - the point of the table: anything else is a failure
            return name, "FAILS", f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
    warned = [str(w.message) for w in caught if issubclass(w.category, torchsym.InconclusiveWarning)]
    answer = f"{report.group.name}" + (" (inconclusive: warned)" if warned else "")
    return name, "answer", answer


def _cli_row(name, args):
    proc = subprocess.run([sys.executable, "-m", "torchsym", *args], capture_output=True, text=True, timeout=600)
    err = [line for line in proc.stderr.splitlines() if line.startswith("torchsym:")]
    traceback = "Traceback" in proc.stderr
    if proc.returncode == 2 and err and not traceback:
        return name, "clear error (status 2)", err[-1]
    if proc.returncode == 0 and not traceback:
        group = next((line for line in proc.stdout.splitlines() if line.strip().startswith("group:")), "")
        warn = next((line for line in err if "warning" in line), "")
        return name, "answer", (group.strip() + (f"; {warn}" if warn else ""))[:160]
    return name, f"FAILS (status {proc.returncode})", (proc.stderr.strip().splitlines() or [""])[-1][:160]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = ap.parse_args(argv)
    rows = [("API", *_api_row(n, c)) for n, c in _api_cases()]
    with tempfile.TemporaryDirectory() as tmp:
        rows += [("CLI", *_cli_row(n, a)) for n, a in _cli_cases(Path(tmp))]
    if args.markdown:
        print("| where | input | outcome | answer or message |")
        print("|---|---|---|---|")
    for where, name, outcome, text in rows:
        text = text.replace("|", "\\|")
        print(f"| {where} | {name} | {outcome} | {text} |" if args.markdown else f"{where:4s} {name:38s} {outcome:24s} {text}")
    return 0 if all(not r[2].startswith("FAILS") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
