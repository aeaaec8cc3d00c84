#!/usr/bin/env python3
"""Side-by-side throughput: demdeck and LIGGGHTS on the same settled beds, in one run.

    python3 benches/vs_liggghts.py [--scenes bed2k,bed20k] [--reps 2] [--threads 1,2]

For each scene both codes settle the same bed once (not timed), then the timed blocks run
alternately (LIGGGHTS, demdeck, LIGGGHTS, demdeck, ...) for each thread/rank count. Printed
per scene and thread count: particle-steps per second of each code (median over blocks and
repetitions), their ratio, steps timed, demdeck's time per engine stage, and peak memory per
particle. Needs `liggghts` and `mpirun` on PATH (tools/setup.sh installs them) and a release
build (`cargo build --release`). LIGGGHTS inputs: benches/liggghts/ (identical physics:
hooke/stiffness, tangential history, rolling_friction cdt; dt 3e-6 s, skin 0.7 mm).
"""
import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEMDECK = os.path.join(ROOT, "target", "release", "demdeck")
SCENES = {
    # name: (N, L box side m, HINS top of insertion m, settle time s, steps per timed block)
    "bed2k": (2000, 0.06, 0.14, 0.4, 3000),
    "bed20k": (20000, 0.19, 0.14, 0.4, 500),
}
LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def run(cmd, cwd):
    """Run `cmd` under /usr/bin/time; return (stdout, peak RSS in KiB)."""
    p = subprocess.run(["/usr/bin/time", "-f", "MAXRSS %M"] + cmd, cwd=cwd,
                       capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    rss = int(re.findall(r"MAXRSS (\d+)", p.stderr)[-1])
    return p.stdout, rss


def liggghts_cmd(ranks, args):
    base = ["liggghts"] if ranks == 1 else ["mpirun", "--allow-run-as-root", "-np", str(ranks), "liggghts"]
    return base + args


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="bed2k")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--threads", default="1,2")
    a = ap.parse_args()
    threads = [int(t) for t in a.threads.split(",")]
    if not os.path.exists(DEMDECK):
        sys.exit("build first: cargo build --release")
    if shutil.which("liggghts") is None:
        sys.exit("liggghts not found: bash tools/setup.sh")
    machine = f"{os.cpu_count()} cores, {subprocess.run(['uname', '-m'], capture_output=True, text=True).stdout.strip()}"
    print(f"# demdeck vs LIGGGHTS 3.8.0, {machine}; medians of timed blocks x {a.reps} repetitions\n")
    print("| scene | threads/ranks | LIGGGHTS p-steps/s | demdeck p-steps/s | ratio | steps timed | contacts per particle LIGGGHTS / demdeck | demdeck stages (neighbor/pair/walls/integrate) | peak memory demdeck / LIGGGHTS per particle |")
    print("|---|---|---|---|---|---|---|---|---|")
    for scene in a.scenes.split(","):
        n, box, hins, tset, nt = SCENES[scene]
        work = tempfile.mkdtemp(prefix=f"demdeck-bench-{scene}-")
        for f in ("in.settle", "in.bench", "material.in"):
            shutil.copy(os.path.join(ROOT, "benches", "liggghts", f), work)
        nset = round(tset / 5e-6)
        run(liggghts_cmd(1, ["-in", "in.settle", "-var", "N", str(n), "-var", "L", str(box), "-var", "HINS", str(hins),
                            "-var", "DTS", "5e-6", "-var", "NSET", str(nset), "-var", "TAG", scene]), work)
        sets = ["--set", f"N={n}", "--set", f"L={box}", "--set", f"HINS={hins}", "--set", f"TSET={tset}", "--set", f"NT={nt}"]
        for t in threads:
            lg, dd, lrss, drss, stages, lcn, dcn = [], [], 0, 0, None, float("nan"), float("nan")
            for _ in range(a.reps):
                out, rss = run(liggghts_cmd(t, ["-in", "in.bench", "-var", "TAG", scene, "-var", "NT", str(nt)]), work)
                blocks = [(float(m[0]), int(m[2]), int(m[3])) for m in LOOP.findall(out)][1:]  # first: warm-up
                lg += [atoms * steps / sec for sec, steps, atoms in blocks]
                lrss = max(lrss, rss)
                thermo = [l.split() for l in out.splitlines() if re.match(r"^\s*\d+\s+\d+\s+\S+\s+\S+\s+\S+\s*$", l)]
                lcn = float(thermo[-1][3]) if thermo else float("nan")
                odir = os.path.join(work, f"dd{t}")
                _, rss = run([DEMDECK, "run", os.path.join(ROOT, "decks", "bench", "bed.deck"), "--quiet",
                              "--threads", str(t), "--out", odir] + sets, ROOT)
                s = json.load(open(os.path.join(odir, "summary.json")))
                timed = [st for st in s["stages"] if st["kind"] == "run"][2:]  # settle, warm-up
                dd += [s["particles"] * st["steps"] / st["wall_s"] for st in timed]
                # demdeck counts each contact once, walls included: per particle, both ends.
                dcn = 2 * s["measures"]["contacts"]["value"] / s["particles"]
                drss = max(drss, rss)
                tot = sum(s["timings_s"].values())
                stages = "/".join(f"{100 * v / tot:.0f}%" for v in s["timings_s"].values())
            lm, dm = statistics.median(lg), statistics.median(dd)
            print(f"| {scene} ({n}) | {t} | {lm / 1e6:.2f} M | {dm / 1e6:.2f} M | {dm / lm:.2f}x | 3 x {nt} | {lcn:.2f} / {dcn:.2f} | {stages} | "
                  f"{drss * 1024 / n:.0f} B / {lrss * 1024 / n:.0f} B |")
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
