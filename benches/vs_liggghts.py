#!/usr/bin/env python3
"""Side-by-side throughput: demdeck and LIGGGHTS on the same scenes, in one run.

    python3 benches/vs_liggghts.py [--scenes bed2k,bed20k,flow20k,mix,box,cylinder,drum,plate,clumps] [--reps 2]
                                   [--threads 1,2] [--features] [--keep DIR]

Scenes:
  bed2k, bed20k, bed100k  settled beds of 5 mm POM, periodic x y (decks/bench/bed.deck; the
                          LIGGGHTS side is the hand-written benches/liggghts/in.settle + in.bench
                          behind the issue's reference figures, identical physics)
  flow2k, flow20k         the 2,000 and 20,000 beds settled, then timed with gravity tilted by
                          30 deg about y (a bed starting to flow; `--set TILT=30 deg` of the deck,
                          `fix gravity ... vector sin 0 -cos` in LIGGGHTS)
  mix                     settled bed of 5/7/10 mm POM (decks/bench/mix.deck and its export)
  box                     4/5/6 mm POM settled in a closed box with side walls, nothing periodic
                          (decks/bench/box.deck and its export)
  cylinder                3/5/8 mm POM settled in an upright cylinder on a floor, the study's
                          container (decks/bench/cylinder.deck and its export)
  drum, plate             the shipped decks/drum.deck and decks/vibrating_plate.deck and their
                          exports (LIGGGHTS runs their moving walls as meshes), whole runs timed
  clumps                  demdeck only: settled bed of 10-sphere gravel clumps (decks/bench/clumps.deck)

Any other deck, with its variables overridden (a scene the list does not have):
    python3 benches/vs_liggghts.py --deck decks/bench/mix.deck --set N=5000 --set L=0.12 --timed blocks
  runs the deck and its LIGGGHTS export (`demdeck liggghts --set ...`) whole, settling included,
  each repetition; `--timed blocks` times the last three run stages (a bench-shaped deck:
  settle, warm-up, three blocks), `--timed all` (the default) every run stage.

Bench decks settle first (not timed; demdeck settles once per scene and continues from that
checkpoint, as LIGGGHTS from its restart file; with `--keep DIR` the beds' settled states
stay in DIR/SCENE and a later invocation reuses them: the 100,000 bed takes most of an hour
to settle), then run a warm-up block and three timed blocks. Both codes run alternately
(LIGGGHTS, demdeck, LIGGGHTS, demdeck, ...) for each thread/rank count.
Printed per scene and thread count: particle-steps per second of each code (median over
timed blocks and repetitions), their ratio (with several repetitions, the range of each
repetition's own ratio after it: the VM's swings; the ratio of the overall medians can fall
outside it when the two codes' medians come from different repetitions), the steps timed,
demdeck's time per engine stage, and peak memory (RSS) per particle. `--features` also runs bed2k in demdeck with
rolling friction off and with all friction off, to show what each kernel costs.
Needs a release build (`cargo build --release`) and, for the LIGGGHTS columns, `liggghts`
and `mpirun` on PATH (tools/setup.sh installs them).
"""
import argparse
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEMDECK = os.path.join(ROOT, "target", "release", "demdeck")
BEDS = {
    # name: (N, L box side m, HINS top of insertion m, settle time s, steps per timed block)
    "bed2k": (2000, 0.06, 0.14, 0.4, 3000),
    "bed20k": (20000, 0.19, 0.14, 0.4, 500),
    "bed100k": (100000, 0.42, 0.16, 0.4, 200),  # 0.14 holds only 99,558
}
# Flowing beds: a bed of BEDS settled, then timed with gravity tilted by this about y (deg).
FLOWS = {"flow2k": ("bed2k", 30.0), "flow20k": ("bed20k", 30.0)}
DECKS = {
    # name: (deck, timed stages: "blocks" = the last three run stages, "all" = every run)
    "mix": ("decks/bench/mix.deck", "blocks"),
    "drum": ("decks/drum.deck", "all"),
    "plate": ("decks/vibrating_plate.deck", "all"),
    "clumps": ("decks/bench/clumps.deck", "blocks"),
    "box": ("decks/bench/box.deck", "blocks"),
    "cylinder": ("decks/bench/cylinder.deck", "blocks"),
}
DEMDECK_ONLY = {"clumps"}
LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def run(cmd, cwd):
    """Run `cmd` under /usr/bin/time; return (stdout and stderr, peak RSS in KiB)."""
    p = subprocess.run(["/usr/bin/time", "-f", "MAXRSS %M"] + cmd, cwd=cwd,
                       capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    rss = int(re.findall(r"MAXRSS (\d+)", p.stderr)[-1])
    return p.stdout + p.stderr, rss


def liggghts_cmd(ranks, args):
    base = ["liggghts"] if ranks == 1 else ["mpirun", "--allow-run-as-root", "-np", str(ranks), "liggghts"]
    return base + args


def demdeck(deck, threads, out, sets, timed, settled=None):
    """Run a deck; return (p-steps/s per timed stage, particles, summary, peak RSS KiB).
    With `settled`: the first run settles there and writes the bench deck's checkpoint
    (`restart ... file settled.ckpt`); later runs continue from a copy of it, so each
    scene settles once (the results are bit-identical to settling again)."""
    restart = []
    if settled is not None:
        if os.path.exists(os.path.join(settled, "settled.ckpt")):
            shutil.rmtree(out, ignore_errors=True)
            shutil.copytree(settled, out)
            restart = ["--restart", os.path.join(out, "settled.ckpt")]
        else:
            out = settled
    _, rss = run([DEMDECK, "run", os.path.join(ROOT, deck), "--quiet", "--threads", str(threads),
                  "--out", out] + sets + restart, ROOT)
    s = json.load(open(os.path.join(out, "summary.json")))
    runs = run_stages(s)
    stages = runs[-3:] if timed == "blocks" else runs
    n = s["particles"]
    if timed == "all":
        rates = [n * sum(st["steps"] for st in stages) / sum(st["wall_s"] for st in stages)]
    else:
        rates = [n * st["steps"] / st["wall_s"] for st in stages]
    return rates, n, s, rss


def run_stages(summary):
    """The stages of a demdeck summary that step: `run` and `run until rest`."""
    return [st for st in summary["stages"] if st["kind"] in ("run", "run_until_rest")]


def loops(out, timed):
    """LIGGGHTS p-steps/s of the timed runs, from its "Loop time" lines."""
    blocks = [(float(m[0]), int(m[2]), int(m[3])) for m in LOOP.findall(out)]
    if timed == "blocks":
        return [atoms * steps / sec for sec, steps, atoms in blocks[-3:]]
    blocks = [b for b in blocks if b[1] > 0]
    return [sum(a * st for _, st, a in blocks) / sum(sec for sec, _, _ in blocks)]


def stages_of(s):
    tot = sum(s["timings_s"].values())
    return " / ".join(f"{k} {100 * v / tot:.0f}%" for k, v in s["timings_s"].items())


def row(scene, t, lg, dd, steps, stages, dmem, lmem):
    """`lg`, `dd`: each repetition's block rates (LIGGGHTS's empty without it). The ratio is
    that of the medians over all blocks; with several repetitions, the range of the
    repetitions' own ratios follows it (each LIGGGHTS run against the demdeck run after it),
    to show how far the machine's swings move one sample."""
    lm = statistics.median(x for r in lg for x in r) if lg else float("nan")
    dm = statistics.median(x for r in dd for x in r)
    ratio = f"{dm / lm:.2f}x" if lg else "-"
    if len(lg) > 1:
        each = [statistics.median(d) / statistics.median(l) for l, d in zip(lg, dd)]
        ratio += f" ({min(each):.2f}-{max(each):.2f})"
    lcol = f"{lm / 1e6:.2f} M" if lg else "-"
    lmem = f"{lmem:.0f} B" if lg else "-"
    print(f"| {scene} | {t} | {lcol} | {dm / 1e6:.2f} M | {ratio} | {steps} | {stages} | {dmem:.0f} B / {lmem} |",
          flush=True)


def bed(scene, threads, reps, have_liggghts, sets=(), label=None, keep=None):
    """With `keep`: the settled states stay in keep/scene and later invocations reuse them.
    A scene of FLOWS times its base bed tilted: kept, it starts from the base bed's settled
    states when they exist (demdeck's checkpoint is taken in the settling stage, before the
    tilt, so it continues the tilted deck too)."""
    base, tilt = FLOWS.get(scene, (scene, 0.0))
    n, box, hins, tset, nt = BEDS[base]
    if keep:
        work = os.path.join(os.path.abspath(keep), scene)
        os.makedirs(work, exist_ok=True)
    else:
        work = tempfile.mkdtemp(prefix=f"demdeck-bench-{scene}-")
    for f in ("in.settle", "in.bench", "material.in"):
        shutil.copy(os.path.join(ROOT, "benches", "liggghts", f), work)
    restart = os.path.join(work, f"bed_{scene}.restart")
    shared = os.path.join(os.path.dirname(work), base, f"bed_{base}.restart")
    settled = os.path.join(work, "settled")
    base_settled = os.path.join(os.path.dirname(work), base, "settled")
    if base != scene and keep:
        # A flow's bed settles as its base bed's (the same inputs up to the tilt): kept, the
        # base's settled states are reused.
        if have_liggghts and not os.path.exists(restart) and os.path.exists(shared):
            shutil.copy(shared, restart)
        if not os.path.exists(settled) and os.path.exists(base_settled):
            shutil.copytree(base_settled, settled)
    if have_liggghts and not os.path.exists(restart):
        run(liggghts_cmd(1, ["-in", "in.settle", "-var", "N", str(n), "-var", "L", str(box), "-var", "HINS",
                            str(hins), "-var", "DTS", "5e-6", "-var", "NSET", str(round(tset / 5e-6)),
                            "-var", "TAG", scene]), work)
    sets = ["--set", f"N={n}", "--set", f"L={box}", "--set", f"HINS={hins}", "--set", f"TSET={tset}",
            "--set", f"NT={nt}"] + (["--set", f"TILT={tilt} deg"] if tilt else []) + list(sets)
    a = math.radians(tilt)
    gravity = ["-var", "GX", f"{math.sin(a):.17g}", "-var", "GZ", f"{-math.cos(a):.17g}"]
    for t in threads:
        lg, dd, lrss, drss, s = [], [], 0, 0, None
        for _ in range(reps):
            if have_liggghts:
                out, rss = run(liggghts_cmd(t, ["-in", "in.bench", "-var", "TAG", scene, "-var", "NT", str(nt)]
                                            + gravity), work)
                lg.append(loops(out, "blocks"))
                lrss = max(lrss, rss)
            rates, _, s, rss = demdeck("decks/bench/bed.deck", t, os.path.join(work, f"dd{t}"), sets, "blocks",
                                       settled)
            dd.append(rates)
            drss = max(drss, rss)
        row(label or f"{scene} ({n})", t, lg, dd, f"3 x {nt}", stages_of(s), drss * 1024 / n, lrss * 1024 / n)
    if not keep:
        shutil.rmtree(work, ignore_errors=True)


def deck_scene(scene, threads, reps, have_liggghts, deck=None, timed=None, sets=()):
    """A scene of DECKS, or (`deck`) any deck with `sets` applied, settling each repetition."""
    if deck is None:
        deck, timed = DECKS[scene]
    work = tempfile.mkdtemp(prefix="demdeck-bench-")
    with_lg = have_liggghts and scene not in DEMDECK_ONLY
    if with_lg:
        lgdir = os.path.join(work, "liggghts")
        out, _ = run([DEMDECK, "liggghts", os.path.join(ROOT, deck), "-o", lgdir] + list(sets), ROOT)
        if "not comparable" in out:
            # The export says its LIGGGHTS scene differs (clumps as single spheres).
            print(f"{scene}: the LIGGGHTS export is not comparable (see `demdeck liggghts`); demdeck only")
            with_lg = False
    for t in threads:
        lg, dd, lrss, drss, s, n = [], [], 0, 0, None, 1
        for _ in range(reps):
            if with_lg:
                out, rss = run(liggghts_cmd(t, ["-in", "in.liggghts", "-echo", "none"]), lgdir)
                lg.append(loops(out, timed))
                lrss = max(lrss, rss)
            settled = os.path.join(work, "settled") if timed == "blocks" and not sets and scene in DECKS else None
            rates, n, s, rss = demdeck(deck, t, os.path.join(work, f"dd{t}"), list(sets), timed, settled)
            dd.append(rates)
            drss = max(drss, rss)
        runs = run_stages(s)
        steps = f"3 x {runs[-1]['steps']}" if timed == "blocks" else f"{sum(st['steps'] for st in runs)} (whole run)"
        row(f"{scene} ({n})", t, lg, dd, steps, stages_of(s), drss * 1024 / n, lrss * 1024 / n)
    shutil.rmtree(work, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="bed2k")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--features", action="store_true")
    ap.add_argument("--deck", help="any deck instead of --scenes (path from the repository root or absolute)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a variable of --deck (repeatable)")
    ap.add_argument("--keep", metavar="DIR",
                    help="keep the beds' settled states in DIR/SCENE and reuse them in later invocations "
                         "(delete DIR after changing the bed deck, its physics or the LIGGGHTS inputs)")
    ap.add_argument("--timed", choices=["all", "blocks"], default="all",
                    help="with --deck: time every run stage, or the last three")
    a = ap.parse_args()
    if a.set and not a.deck:
        ap.error("--set needs --deck")
    threads = [int(t) for t in a.threads.split(",")]
    if not os.path.exists(DEMDECK):
        sys.exit("build first: cargo build --release")
    have_liggghts = shutil.which("liggghts") is not None
    if not have_liggghts:
        print("liggghts not found (bash tools/setup.sh installs it): demdeck columns only\n")
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    print(f"# demdeck vs LIGGGHTS 3.8.0 on {os.cpu_count()} cores ({cpu}); medians of timed blocks x {a.reps} repetitions\n")
    print("| scene (particles) | threads/ranks | LIGGGHTS p-steps/s | demdeck p-steps/s | ratio (range over repetitions) | steps timed | demdeck stages | peak RSS per particle demdeck / LIGGGHTS |")
    print("|---|---|---|---|---|---|---|---|")
    if a.deck:
        sets = [x for kv in a.set for x in ("--set", kv)]
        label = " ".join([a.deck] + a.set)
        deck_scene(label, threads, a.reps, have_liggghts, os.path.abspath(a.deck), a.timed, sets)
        return
    for scene in a.scenes.split(","):
        if scene in BEDS or scene in FLOWS:
            bed(scene, threads, a.reps, have_liggghts, keep=a.keep)
        else:
            deck_scene(scene, threads, a.reps, have_liggghts)
    if a.features:
        for label, sets in (("bed2k, rolling friction off", ["--set", "MUROLL=0"]),
                            ("bed2k, all friction off", ["--set", "MUROLL=0", "--set", "MU_PP=0", "--set", "MU_PW=0"])):
            bed("bed2k", threads[:1], a.reps, False, sets, label)


if __name__ == "__main__":
    main()
