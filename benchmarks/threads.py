"""Torch thread policy beside other work: training and inference of the pose network at 1 and
2 torch threads, with and without passive OpenMP waiting, while 0, 1 or 2 other processes keep
cores busy.

    python benchmarks/threads.py [--profile full] [--busy 0 1 2] [--seconds 6]

Each cell of the table is measured in a fresh Python process (the OpenMP wait policy is read
once, when torch loads), running for about ``--seconds``:

* ``train``: forward, loss and backward of the profile's CPM on a batch of the profile's size
  (random crops and targets: the cost is the same), steps per second;
* ``infer1``: the network on one crop at a time (a video frame's pedestrian), crops per second;
* ``infer64``: the network on batches of 64 crops, crops per second.

The busy processes are ``python -c "while True: pass"``, one core each.  The table gives each
rate as a share of the best setting's rate for that load (1.00 = the best), so the default can
be chosen as the setting that is never much worse than the best.  On a machine with other work
running the numbers say nothing: run it on a quiet machine.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

WORKER = r"""
import json, sys, time
import torch
from pedphone_lib.pose.settings import model_config, resolve_settings
from pedphone_lib.pose.cpm import build
threads, part, seconds, profile = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), sys.argv[4]
torch.set_num_threads(threads)
torch.manual_seed(0)
st = resolve_settings(profile)
net = build(model_config(st))
h, w = st["input_size"]
def rate(step, per):
    step()                                   # warm-up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        step()
        n += 1
    return n * per / (time.perf_counter() - t0)
if part == "train":
    net.train()
    opt = torch.optim.SGD(net.parameters(), lr=1e-3)
    b = int(st["batch_size"])
    x = torch.rand(b, 3, h, w)
    out = net(x)
    y = [torch.rand_like(o) for o in out]
    def step():
        opt.zero_grad()
        loss = sum(((o - t) ** 2).mean() for o, t in zip(net(x), y))
        loss.backward()
        opt.step()
    r = rate(step, 1)
else:
    net.eval()
    b = 1 if part == "infer1" else 64
    x = torch.rand(b, 3, h, w)
    def step():
        with torch.inference_mode():
            net(x)
    r = rate(step, b)
print(json.dumps({"rate": r}))
"""


def measure(threads: int, part: str, passive: bool, seconds: float, profile: str) -> float:
    env = dict(os.environ)
    env.pop("OMP_WAIT_POLICY", None)
    if passive:
        env["OMP_WAIT_POLICY"] = "PASSIVE"
    env["OMP_NUM_THREADS"] = str(threads)
    out = subprocess.run([sys.executable, "-c", WORKER, str(threads), part, str(seconds), profile],
                         env=env, capture_output=True, text=True, check=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1])["rate"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="full", choices=("smoke", "class", "full"))
    ap.add_argument("--busy", type=int, nargs="+", default=[0, 1, 2], help="other busy processes")
    ap.add_argument("--seconds", type=float, default=6.0, help="timing per cell (s)")
    ap.add_argument("--json", default=None, help="also write the table here")
    a = ap.parse_args(argv)
    settings = [(t, p) for t in (1, 2) for p in (False, True)]
    parts = ("train", "infer1", "infer64")
    rows = []
    print(f"{os.cpu_count()} CPUs; profile {a.profile}; rates (steps or crops per second) and their share of "
          "the best setting under the same load")
    for busy in a.busy:
        procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(busy)]
        try:
            time.sleep(0.5)
            rates = {s: {part: measure(s[0], part, s[1], a.seconds, a.profile) for part in parts} for s in settings}
        finally:
            for p in procs:
                p.kill()
                p.wait()
        best = {part: max(rates[s][part] for s in settings) for part in parts}
        for s in settings:
            row = {"busy": busy, "threads": s[0], "omp_wait": "PASSIVE" if s[1] else "default"}
            for part in parts:
                row[part] = round(rates[s][part], 2)
                row[part + "_share"] = round(rates[s][part] / best[part], 3)
            rows.append(row)
            print(f"busy {busy}  threads {s[0]}  wait {row['omp_wait']:8s}  " + "  ".join(
                f"{part} {row[part]:8.2f} ({row[part + '_share']:.2f})" for part in parts), flush=True)
    worst = {}
    for s in settings:
        sel = [r for r in rows if (r["threads"], r["omp_wait"] == "PASSIVE") == s]
        worst[s] = min(min(r[p + "_share"] for p in parts) for r in sel)
    pick = max(settings, key=lambda s: worst[s])
    for s in settings:
        print(f"threads {s[0]}, wait {'PASSIVE' if s[1] else 'default'}: worst share over loads and parts "
              f"{worst[s]:.2f}")
    print(f"never much worse than the best: threads {pick[0]}, wait {'PASSIVE' if pick[1] else 'default'} "
          f"(worst share {worst[pick]:.2f})")
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
