#!/usr/bin/env python3
"""Cost per unit of pair work, from profiles: compare two demdeck builds when the VM is too
noisy for wall times.

    python3 benches/profile_share.py --keep DIR [--scene bed20k] [--threads 2] [--pairs 6] OLD NEW

OLD and NEW are demdeck binaries. Each pair of runs continues the kept settled bed
(`DIR/SCENE/settled/settled.ckpt`, made by `benches/vs_liggghts.py --scenes SCENE --keep DIR`)
through the bench deck's blocks under `perf record`, OLD then NEW. A run's samples are counted
against its samples in the pair work (the screen and the lanes: `screen::*`, `lanes::*`),
which both builds do alike, so the ratio is the cost per unit of pair work whatever speed the
VM gave the run. Printed per run: all / pair, drift / pair, idle threads / pair; then the mean
of each build and the ratio NEW / OLD of the means with the range of the pairs' own ratios.
Needs `perf` (linux-perf) with permission to record (root, or perf_event_paranoid <= 1).
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from vs_liggghts import BEDS  # noqa: E402  (the bench beds' sizes, one table for both scripts)

SAMPLE = re.compile(r"\s*[\d.]+%\s+(\d+)\s+(.*)")


def shares(report):
    """(all, pair, drift, idle) sample counts of a `perf report --sort sym` text."""
    tot = pair = drift = idle = 0
    for line in report.splitlines():
        m = SAMPLE.match(line)
        if not m:
            continue
        n, sym = int(m.group(1)), m.group(2)
        tot += n
        pair += n * ("screen::" in sym or "lanes::" in sym)
        drift += n * ("integrate::avx2::drift" in sym or "drift_plain" in sym)
        idle += n * any(k in sym for k in ("sched_yield", "__schedule", "rayon_core", "crossbeam"))
    return tot, pair, drift, idle


def run(binary, scene, threads, keep, work):
    n, box, hins, tset, nt = BEDS[scene]
    out = os.path.join(work, "out")
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    shutil.copy(os.path.join(keep, scene, "settled", "settled.ckpt"), out)
    data = os.path.join(work, "perf.data")
    sets = [f"N={n}", f"L={box}", f"HINS={hins}", f"TSET={tset}", f"NT={nt}"]
    cmd = ["perf", "record", "-q", "-F", "1999", "-o", data, binary, "run",
           os.path.join(ROOT, "decks", "bench", "bed.deck"), "--quiet", "--threads", str(threads),
           "--out", out, "--restart", os.path.join(out, "settled.ckpt")]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rep = subprocess.run(["perf", "report", "-i", data, "--no-children", "--stdio", "--sort", "sym",
                          "-F", "overhead,sample,sym"], check=True, capture_output=True, text=True)
    tot, pair, drift, idle = shares(rep.stdout)
    return tot / pair, drift / pair, idle / pair


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--keep", required=True, help="the --keep folder of benches/vs_liggghts.py")
    ap.add_argument("--scene", default="bed20k", choices=sorted(BEDS))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pairs", type=int, default=6)
    ap.add_argument("old")
    ap.add_argument("new")
    a = ap.parse_args()
    res = {"old": [], "new": []}
    with tempfile.TemporaryDirectory(prefix="demdeck-share-") as work:
        for _ in range(a.pairs):
            for key in ("old", "new"):
                r = run(os.path.abspath(getattr(a, key)), a.scene, a.threads, a.keep, work)
                res[key].append(r)
                print(f"{key}: all/pair {r[0]:.4f}  drift/pair {r[1]:.4f}  idle/pair {r[2]:.4f}", flush=True)
    mean = {k: [sum(r[i] for r in v) / len(v) for i in range(3)] for k, v in res.items()}
    own = [n[0] / o[0] for o, n in zip(res["old"], res["new"])]
    print(f"{a.scene}, {a.threads} threads, {a.pairs} pairs: all/pair old {mean['old'][0]:.4f}, "
          f"new {mean['new'][0]:.4f}: new/old {mean['new'][0] / mean['old'][0]:.4f} "
          f"(pairs {min(own):.4f}-{max(own):.4f}); drift/pair {mean['old'][1]:.4f} -> "
          f"{mean['new'][1]:.4f}; idle/pair {mean['old'][2]:.4f} -> {mean['new'][2]:.4f}")


if __name__ == "__main__":
    main()
