#!/usr/bin/env python3
"""Run time against error: what the speed-for-accuracy choices cost and buy.

    python3 benches/accuracy.py [--cases drop,drum,slump] [--work out/accuracy] [--fresh]
                                [--no-liggghts] [--report-only] [--readme benches/README.md]

For the drop (decks/drop.deck: rebound ratio), drum (decks/drum.deck: dynamic angle of
repose) and reduced slump (decks/bench/slump_small.deck: static angle of repose) decks,
one parameter at a time is swept around the deck's own settings:

  dt    time step as a fraction of the contact duration t_n: t_n/10, /15, /20, /25, /50
        (`timestep auto fraction F`; the builder refuses steps above t_n/10, so t_n/5 cannot
        run: MAX_STEP_FRACTION in src/scene/build.rs)
  kn    normal stiffness 1e4 / 1e5 / 1e6 N/m (all contacts), at the deck's dt fraction (so a
        stiffer contact also gets a proportionally shorter step)
  skin  neighbour skin 0.2 / 0.5 / 1 x the particle radius (0.5 / 1.25 / 2.5 mm)

Case `drumlong` is the drum deck run 10 s (91 angle samples instead of 11), because the
shipped deck's 11-sample mean scatters by degrees from seed to seed.

Each run's measured quantity is compared with a converged reference run of the same deck
(k_n = 1e5 N/m as in the study and the decks, default skin, a fine step: t_n/200 for the
drop, t_n/100 for drum and slump). Angles in a drum or a heap are chaotic: a different
insertion seed (extra `seed` runs at the deck's settings) shows the run-to-run scatter, the
floor below which an "error" means nothing.

Run time is the CPU time (user + system) of the child process, from
resource.getrusage(RUSAGE_CHILDREN) deltas, single-threaded (`--threads 1`), under
`nice -n 15`: the machine is shared with other builds and benchmarks, which makes wall time
noisy; wall time is recorded as well.

LIGGGHTS (when `liggghts` is on PATH) runs each deck once at the deck's settings: the scene
is exported with `demdeck liggghts DECK -o DIR` (moving and finite walls as meshes), run with
`liggghts -in in.liggghts`, and its dump is measured by the same measure code
(examples/measure_dump.rs: src/measure's repose and drum, the probe's rebound logic).

Outputs in the work folder: results.json (every run, cached: rerunning skips runs already
done unless --fresh), points.csv, accuracy.png (CPU time against error, one series per swept
parameter, one panel per deck, LIGGGHTS as a separate marker; drawn by
examples/accuracy_plot.rs with plotters, because matplotlib and gnuplot are not installed
here), report.md; and the section "Run time against error" of benches/README.md (between
its markers; the rest of the file is left alone).

Needs `cargo build --release --examples` (demdeck, measure_dump, accuracy_plot).
"""
import argparse
import csv
import json
import math
import os
import platform
import re
import resource
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REL = os.path.join(ROOT, "target", "release")
DEMDECK = os.environ.get("DEMDECK", os.path.join(REL, "demdeck"))
EXPORTER = DEMDECK
MEASURE = os.path.join(REL, "examples", "measure_dump")
PLOT = os.path.join(REL, "examples", "accuracy_plot")
NICE = ["nice", "-n", "15"]

RADIUS = 2.5e-3  # all three decks: 5 mm POM spheres
DT_FRACS = [(0.1, "t_n/10"), (1 / 15, "t_n/15"), (0.05, "t_n/20"), (0.04, "t_n/25"), (0.02, "t_n/50")]
KNS = [(1e4, "1e4 N/m"), (1e5, "1e5 N/m"), (1e6, "1e6 N/m")]
SKINS = [(0.2 * RADIUS, "0.2 r"), (0.5 * RADIUS, "0.5 r"), (1.0 * RADIUS, "1 r")]

CASES = {
    "drop": dict(
        deck="decks/drop.deck", measure="rebound", unit="", what="rebound ratio (e_n = 0.80)",
        base=dict(kn=1e5, dtfrac=0.02, skin=0.5e-3), ref_dtfrac=0.005, ref_label="t_n/200",
        seeds=[], exact=0.80, reps=5, scan=list(range(10, 61)),
        lig_extra=[("liggghts_dt20", dict(kn=1e5, dtfrac=0.05, skin=0.5e-3))]),
    "drum": dict(
        deck="decks/drum.deck", measure="angle", unit="deg", what="dynamic angle of repose",
        base=dict(kn=1e5, dtfrac=0.05, skin=0.5e-3), ref_dtfrac=0.01, ref_label="t_n/100",
        seeds=[8, 9, 10], exact=None),
    # The same drum run 10 s instead of 2.05 s (91 samples instead of 11): the 11-sample mean of
    # the shipped deck scatters by degrees between seeds, which hides the time-step error.
    # No LIGGGHTS run (a 10 s mesh drum costs it several minutes).
    "drumlong": dict(
        deck="decks/drum.deck", measure="angle", unit="deg",
        what="dynamic angle of repose, 10 s run (`--set tend=10.05`)",
        base=dict(kn=1e5, dtfrac=0.05, skin=0.5e-3, tend=10.05), ref_dtfrac=0.01, ref_label="t_n/100",
        seeds=[8, 9], exact=None, liggghts=False, ensembles=[(0.1, [8, 9])]),
    "slump": dict(
        deck="decks/bench/slump_small.deck", measure="pile", unit="deg",
        what="static angle of repose (reduced slump)",
        base=dict(kn=1e5, dtfrac=0.05, skin=0.5e-3), ref_dtfrac=0.01, ref_label="t_n/100",
        seeds=[2018, 2019, 2020], exact=None, ensembles=[(0.1, [2018, 2019]), (0.02, [2018, 2019])]),
}


def fmt_frac(f):
    return f"t_n/{1 / f:.0f}"


def plan(case):
    """The runs of one case: (key, series, label, settings), reference first."""
    c = CASES[case]
    base = c["base"]
    runs = [("ref", "reference", c["ref_label"], dict(base, dtfrac=c["ref_dtfrac"]))]
    runs.append(("base", "base", f"{fmt_frac(base['dtfrac'])}, 1e5 N/m, skin 0.2 r", dict(base)))
    for f, lab in DT_FRACS:
        if not math.isclose(f, base["dtfrac"]):
            runs.append((f"dt{1 / f:.0f}", "dt", lab, dict(base, dtfrac=f)))
    for kn, lab in KNS:
        if kn != base["kn"]:
            runs.append((f"kn{kn:.0e}", "kn", lab, dict(base, kn=kn)))
    for s, lab in SKINS:
        if not math.isclose(s, base["skin"]):
            runs.append((f"skin{s * 1e3:g}mm", "skin", lab, dict(base, skin=s)))
    for seed in c["seeds"]:
        runs.append((f"seed{seed}", "seed", f"seed {seed}", dict(base, seed=seed)))
    # Other seeds at a coarser step: is its mean off the deck's step's mean beyond the scatter?
    for f, seeds in c.get("ensembles", []):
        for seed in seeds:
            runs.append((f"dt{1 / f:.0f}seed{seed}", "ensemble", f"{fmt_frac(f)}, seed {seed}",
                         dict(base, dtfrac=f, seed=seed)))
    return runs


def timed(cmd, cwd=None, log=None):
    """Run cmd; return (returncode, CPU s of the child, wall s, stdout+stderr text)."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.monotonic()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.monotonic() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if log:
        with open(log, "w") as f:
            f.write(p.stdout)
    return p.returncode, cpu, wall, p.stdout


def sets(settings):
    out = []
    for k, v in settings.items():
        out += ["--set", f"{k}={v:.10g}" if isinstance(v, float) else f"{k}={v}"]
    return out


def run_demdeck(case, key, settings, work, reps=1):
    """One run (or the median CPU time of `reps` identical runs, for runs too short to time)."""
    c = CASES[case]
    out = os.path.join(work, case, key)
    cmd = NICE + [DEMDECK, "run", os.path.join(ROOT, c["deck"]), "--threads", "1", "--out", out] + sets(settings)
    cpus, walls = [], []
    for _ in range(reps):
        shutil.rmtree(out, ignore_errors=True)
        os.makedirs(out)
        rc, cpu, wall, text = timed(cmd, log=os.path.join(out, "log.txt"))
        cpus.append(cpu)
        walls.append(wall)
        if rc != 0:
            break
    cpu, wall = sorted(cpus)[len(cpus) // 2], sorted(walls)[len(walls) // 2]
    rec = dict(code="demdeck", rc=rc, cpu_s=cpu, wall_s=wall, settings=settings, reps=len(cpus),
               command=" ".join(cmd[3:]))
    summ = os.path.join(out, "summary.json")
    if rc == 0 and os.path.exists(summ):
        s = json.load(open(summ))
        m = s["measures"].get(c["measure"], {})
        rec.update(value=m.get("value"), std=m.get("std"), steps=s.get("steps"),
                   dt_s=s.get("timestep_s"), lost=s.get("lost"),
                   max_overlap=s["measures"].get("max_overlap_ratio", {}).get("max"),
                   error_msg=m.get("error"))
    else:
        rec.update(value=None, tail=text[-1500:])
    # The dumps are not needed afterwards; keep the summary and log.
    for f in os.listdir(out):
        if f.endswith((".h5", ".xdmf")):
            os.remove(os.path.join(out, f))
    return rec


LIG_TIMESTEP = re.compile(r"^timestep\s+(\S+)", re.M)


def run_liggghts(case, key, settings, work):
    c = CASES[case]
    d = os.path.join(work, case, key)
    shutil.rmtree(d, ignore_errors=True)
    cmd = [EXPORTER, "liggghts", os.path.join(ROOT, c["deck"]), "-o", d] + sets(settings)
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if p.returncode != 0:
        return dict(code="liggghts", value=None, tail=p.stdout[-1500:])
    warnings = [l for l in p.stdout.splitlines() if l.startswith("warning:")]
    if any("motion is left out" in w for w in warnings):
        return dict(code="liggghts", value=None, skipped="the exporter left a wall motion out",
                    warnings=warnings)
    script = os.path.join(d, "in.liggghts")
    text = open(script).read()
    dt = float(LIG_TIMESTEP.search(text).group(1))
    cols = "id type x y z vx vy vz omegax omegay omegaz radius"
    if case == "drop":
        # The rebound needs the velocity just before and after the contact: every step.
        text, n = re.subn(r"^dump drop all custom \d+ ", "dump drop all custom 1 ", text, flags=re.M)
        assert n == 1, "drop dump not found in the export"
        dump, margs = "drop.dump", ["rebound"]
    elif case == "drum":
        dump, margs = "drum.dump", ["drum", "1", "0.018", "1.0", "0.1"]
    elif case == "drumlong":
        raise ValueError("no LIGGGHTS run for drumlong")
    else:
        # The heap's final frame (the dump interval does not divide the run).
        text += f"\ndump final all custom 1 final.dump {cols}\nrun 0\n"
        dump, margs = "final.dump", ["repose"]
    open(script, "w").write(text)
    rc, cpu, wall, out = timed(NICE + ["liggghts", "-in", "in.liggghts"], cwd=d,
                               log=os.path.join(d, "log.txt"))
    rec = dict(code="liggghts", rc=rc, cpu_s=cpu, wall_s=wall, settings=settings, dt_s=dt,
               warnings=warnings, exporter=EXPORTER)
    m = re.findall(r"Loop time of \S+ on \d+ procs for (\d+) steps", out)
    rec["steps"] = sum(int(x) for x in m)
    if rc != 0:
        rec.update(value=None, tail=out[-1500:])
        return rec
    mp = subprocess.run([MEASURE, margs[0], os.path.join(d, dump)] + margs[1:],
                        env=dict(os.environ, DT=repr(dt)), capture_output=True, text=True)
    if mp.returncode != 0:
        rec.update(value=None, tail=mp.stderr[-1500:])
    else:
        r = json.loads(mp.stdout)
        rec.update(value=r["value"], std=r["std"], samples=r["n"])
    for f in os.listdir(d):
        if f.endswith(".dump") and f != dump:
            os.remove(os.path.join(d, f))
    return rec


def machine():
    cpu = ""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}"


def lig_version():
    try:
        p = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", "liggghts"], capture_output=True, text=True)
        return f"LIGGGHTS {p.stdout.strip()}" if p.returncode == 0 else "LIGGGHTS"
    except OSError:
        return "LIGGGHTS"


def analyse(results):
    """Errors against each case's reference; returns rows per case."""
    table = {}
    for case, runs in results.items():
        c = CASES[case]
        ref = runs.get("ref", {}).get("value")
        base_frac = c["base"]["dtfrac"]
        t50 = None
        for key, series, label, settings in plan(case) + [("liggghts", "LIGGGHTS", "", {})]:
            r = runs.get(key)
            if r is None:
                continue
            if math.isclose(settings.get("dtfrac", 0), 0.02) and settings.get("kn") == 1e5 \
                    and math.isclose(settings.get("skin", 0), 0.5e-3) and r.get("code") == "demdeck":
                t50 = r["cpu_s"]
        rows = []
        ligs = [("liggghts", "LIGGGHTS", "", None)] + [(k, "LIGGGHTS", "", None) for k, _ in c.get("lig_extra", [])]
        for key, series, label, settings in plan(case) + ligs:
            r = runs.get(key)
            if r is None:
                continue
            if key.startswith("liggghts"):
                settings = r.get("settings", CASES[case]["base"])
                label = f"{fmt_frac(settings['dtfrac'])}, {settings['kn']:.0e} N/m, skin {settings['skin'] / RADIUS:g} r"
            v = r.get("value")
            err = abs(v - ref) if (v is not None and ref is not None) else None
            param = {"dt": settings.get("dtfrac"), "kn": settings.get("kn"), "skin": settings.get("skin")}
            rows.append(dict(key=key, series=series, label=label, run=r, value=v, error=err, param=param,
                             rel=(err / abs(ref) if err is not None and ref else None),
                             speed50=(t50 / r["cpu_s"] if t50 and r.get("cpu_s") else None)))
        # Scatter between runs that differ only in the seed (the deck's settings).
        seeds = [r["value"] for r in rows if r["series"] in ("seed", "base") and r["value"] is not None]
        scatter = None
        if len(seeds) > 1:
            m = sum(seeds) / len(seeds)
            scatter = math.sqrt(sum((x - m) ** 2 for x in seeds) / (len(seeds) - 1))
        scan = []
        for n in c.get("scan", []):
            r = runs.get(f"scan{n}")
            if r and r.get("value") is not None and ref is not None:
                scan.append((n, r["value"], abs(r["value"] - ref)))
        # Seed ensembles: the deck's step (base + seeds) against each coarser step (its dt row
        # + its ensemble rows); mean and standard error of the mean of each.
        ens = []
        for f, _ in c.get("ensembles", []):
            grp = [r["value"] for r in rows if r["value"] is not None and (
                (r["series"] == "dt" and math.isclose(r["param"]["dt"], f)) or
                (r["series"] == "ensemble" and math.isclose(r["param"]["dt"], f)))]
            if len(grp) > 1 and len(seeds) > 1:
                def ms(v):
                    m = sum(v) / len(v)
                    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))
                    return m, sd / math.sqrt(len(v)), len(v)
                ens.append((fmt_frac(base_frac), ms(seeds), fmt_frac(f), ms(grp)))
        table[case] = dict(rows=rows, ref=ref, scatter=scatter, nseeds=len(seeds), t50=t50, scan=scan, ens=ens)
    return table


def g(x, p=4):
    return "-" if x is None else f"{x:.{p}g}"


def markdown(table, meta):
    out = []
    for case, t in table.items():
        c = CASES[case]
        u = f" {c['unit']}" if c["unit"] else ""
        out.append(f"**{case}** (`{c['deck']}`): {c['what']}; reference ({c['ref_label']}, k_n 1e5 N/m, "
                   f"skin 0.2 r) = {g(t['ref'], 6)}{u}"
                   + (f"; exact {c['exact']}" if c["exact"] is not None else "")
                   + (f"; scatter over {t['nseeds']} seeds at the deck's settings (sample std): {g(t['scatter'], 3)}{u}"
                      if t["scatter"] is not None else "") + ".\n")
        out.append("| series | setting | dt [s] | steps | CPU [s] | speed vs t_n/50 | value | abs. error | rel. error | max overlap / d | notes |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for r in t["rows"]:
            run = r["run"]
            notes = []
            failed = run.get("rc") not in (0, None)
            if failed:
                why = [l.strip() for l in run.get("tail", "").splitlines() if l.strip().startswith("error:")]
                notes.append(f"exit {run['rc']}" + (f": {why[0][len('error:'):].strip()}" if why else ""))
            if run.get("lost"):
                notes.append(f"{run['lost']} lost")
            if run.get("std") is not None and c["unit"]:
                n = 8 if case == "slump" else (run.get("samples") or (91 if case == "drumlong" else 11))
                notes.append(f"std {run['std']:.2g}{u} over {n} {'sectors' if case == 'slump' else 'samples'}"
                             f" (std error of the mean {run['std'] / math.sqrt(n):.2g}{u})")
            if run.get("skipped"):
                notes.append(run["skipped"])
            if run.get("error_msg"):
                notes.append(run["error_msg"])
            mo = run.get("max_overlap")
            out.append("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |".format(
                r["series"], r["label"], g(run.get("dt_s"), 4), run.get("steps", "-"),
                "-" if failed else g(run.get("cpu_s"), 3),
                "-" if (r["speed50"] is None or failed) else f"{r['speed50']:.2f}x",
                g(r["value"], 6), g(r["error"], 3), "-" if r["rel"] is None else f"{100 * r['rel']:.2g} %",
                "-" if mo is None else f"{100 * mo:.2g} %", "; ".join(notes)))
        out.append("")
        for (la, (ma, sa, na), lb, (mb, sb, nb)) in t.get("ens", []):
            out.append(f"Seed ensembles of {case}: {la} {ma:.2f} +- {sa:.2f}{u} (mean +- std error, {na} seeds), "
                       f"{lb} {mb:.2f} +- {sb:.2f}{u} ({nb} seeds): difference {mb - ma:+.2f} +- "
                       f"{math.sqrt(sa * sa + sb * sb):.2f}{u}.\n")
        if t["scan"]:
            out.append(f"Fine time-step scan of {case} (dt = t_n/k, k_n 1e5 N/m; |error| vs the reference):\n")
            out.append("| k | " + " | ".join(str(n) for n, _, _ in t["scan"][:13]) + " |")
            out.append("|---" * (1 + min(13, len(t["scan"]))) + "|")
            for chunk in range(0, len(t["scan"]), 13):
                part = t["scan"][chunk:chunk + 13]
                if chunk:
                    out.append("| k | " + " | ".join(str(n) for n, _, _ in part) + " |")
                out.append("| value | " + " | ".join(f"{v:.4f}" for _, v, _ in part) + " |")
                out.append("| error | " + " | ".join(f"{e:.1e}" for _, _, e in part) + " |")
            for lo, hi in [(10, 19), (20, 29), (30, 39), (40, 60)]:
                errs = [e for n, _, e in t["scan"] if lo <= n <= hi]
                if errs:
                    out.append(f"\nlargest |error| for k = {lo}..{hi}: {max(errs):.2e}")
            out.append("")
    return "\n".join(out)


def write_points(table, path):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["case", "unit", "series", "label", "cpu_s", "error", "value", "param"])
        for case, t in table.items():
            for r in t["rows"]:
                if r["run"].get("cpu_s") is None or r["value"] is None:
                    continue
                label = "LIGGGHTS " + r["label"].split(",")[0] if r["series"] == "LIGGGHTS" else r["label"]
                w.writerow([case, CASES[case]["unit"], r["series"], label, r["run"]["cpu_s"],
                            r["error"], r["value"], r["param"].get(r["series"]) or 0])


BEGIN = "<!-- accuracy.py: begin -->"
END = "<!-- accuracy.py: end -->"


def update_readme(readme, body):
    text = open(readme).read() if os.path.exists(readme) else "# Benchmarks\n"
    block = f"{BEGIN}\n{body}\n{END}"
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip("\n") + "\n\n## Run time against error\n\n" + block + "\n"
    open(readme, "w").write(text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="drop,drum,slump,drumlong")
    ap.add_argument("--work", default=os.path.join(ROOT, "out", "accuracy"))
    ap.add_argument("--fresh", action="store_true", help="rerun runs already in results.json")
    ap.add_argument("--no-liggghts", action="store_true")
    ap.add_argument("--report-only", action="store_true", help="no runs: tables and plot from results.json")
    ap.add_argument("--readme", default=os.path.join(ROOT, "benches", "README.md"),
                    help="file whose 'Run time against error' section is rewritten ('-': none)")
    a = ap.parse_args()
    cases = [c for c in a.cases.split(",") if c]
    os.makedirs(a.work, exist_ok=True)
    rpath = os.path.join(a.work, "results.json")
    results = json.load(open(rpath)) if os.path.exists(rpath) and not a.fresh else {}
    have_lig = shutil.which("liggghts") is not None and not a.no_liggghts
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())

    def save():
        json.dump(results, open(rpath + ".tmp", "w"), indent=1)
        os.replace(rpath + ".tmp", rpath)

    if not a.report_only:
        for case in cases:
            runs = results.setdefault(case, {})
            c = CASES[case]
            todo = [(k, s) for k, _, _, s in plan(case)]
            if have_lig and c.get("liggghts", True):
                todo.append(("liggghts", c["base"]))
                todo += c.get("lig_extra", [])
            todo += [(f"scan{n}", dict(c["base"], dtfrac=1.0 / n)) for n in c.get("scan", [])]
            for key, settings in todo:
                if key in runs and runs[key].get("settings") == settings:
                    continue
                print(f"[{time.strftime('%H:%M:%S')}] {case} {key} {settings}", flush=True)
                rec = run_liggghts(case, key, settings, a.work) if key.startswith("liggghts") else \
                    run_demdeck(case, key, settings, a.work, 1 if key.startswith("scan") else c.get("reps", 1))
                runs[key] = rec
                save()
                print(f"    value {g(rec.get('value'), 6)}  CPU {g(rec.get('cpu_s'), 3)} s  "
                      f"wall {g(rec.get('wall_s'), 3)} s" + (f"  ({rec['skipped']})" if rec.get("skipped") else "")
                      + (f"\n    {rec['tail']}" if rec.get("tail") else ""), flush=True)

    results_sel = {c: results[c] for c in cases if c in results}
    table = analyse(results_sel)
    meta = dict(machine=machine(), started=started)
    md = markdown(table, meta)
    write_points(table, os.path.join(a.work, "points.csv"))
    png = os.path.join(a.work, "accuracy.png")
    if os.path.exists(PLOT):
        p = subprocess.run([PLOT, os.path.join(a.work, "points.csv"), png], capture_output=True, text=True)
        if p.returncode != 0:
            print(f"plot failed: {p.stderr}", file=sys.stderr)
    else:
        print(f"no {PLOT}: run `cargo build --release --examples` for the plot", file=sys.stderr)
    open(os.path.join(a.work, "report.md"), "w").write(md)
    print(md)
    if a.readme and a.readme != "-":
        # The README's copy of the plot sits next to it (out/ is not committed).
        rel_png = os.path.relpath(png, ROOT)
        if os.path.exists(png):
            kept = os.path.join(os.path.dirname(os.path.abspath(a.readme)), "accuracy.png")
            shutil.copyfile(png, kept)
            rel_png = os.path.relpath(kept, ROOT)
        cmd = "python3 benches/accuracy.py" + (f" --cases {a.cases}" if a.cases != "drop,drum,slump,drumlong" else "")
        body = "\n".join([
            f"Measured {time.strftime('%Y-%m-%d', time.gmtime())} with `{cmd}` (results and plot in "
            f"`{os.path.relpath(a.work, ROOT)}/`; plot: `{rel_png}`).",
            f"Machine: {meta['machine']}; shared with other builds and benchmarks while it ran, so the run "
            "time is the CPU time (user + system) of each child process (getrusage RUSAGE_CHILDREN), "
            "1 thread (`--threads 1`), `nice -n 15`; wall times are in results.json. "
            + (f"{lig_version()}, 1 process. " if have_lig else "")
            + "Drop runs last well under a second, mostly start-up and dump writing: their CPU time is the "
            "median of 5 identical runs and says little about the integration cost.",
            "",
            md,
        ])
        update_readme(a.readme, body)
    print(f"plot: {png}\nmachine: {meta['machine']}\n{lig_version() if have_lig else 'LIGGGHTS not run'}")


if __name__ == "__main__":
    main()
