#!/usr/bin/env python3
"""Figures table from Google Benchmark JSON output (bench/*_bench).

Reads one or more files written with --benchmark_out=FILE
--benchmark_out_format=json (or --benchmark_format=json on stdout) and prints,
for each scheme (explicit, implicit, energy-momentum), the CPU time per
node-step for each N and map and its ratio to the baseline measured in the same
binary (default: one 6x6 LU solve), then the steel-wire time-to-solution table
(wall time, ratio to the explicit scheme, accuracy), then the modal-synthesis
real-time factors (bench/synth_bench: seconds of sound per CPU second, CPU time
per mode-step and its ratio to the same count of 2x2 rotations), then the
real-time factor of the nonlinear piano string (string_audio_bench), then the
order-2 (Volterra) synthesis against order 1 and the full string (synth_bench).

    python3 bench/report.py build/bench/results/*.json
    python3 bench/report.py --format markdown --commit abc123 FILE.json

Standard library only. With --benchmark_repetitions, the median aggregate is
used when present, else the mean of the repetitions.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import defaultdict

STEP_RE = re.compile(
    r"^BM_(?P<family>Explicit|Implicit|EnergyMomentum)Step/(?P<map>[A-Za-z0-9_]+)/(?:N:)?(?P<n>\d+)$")
WIRE_RE = re.compile(r"^BM_SteelWire/(?P<scheme>[A-Za-z0-9_]+)")
SYNTH_RE = re.compile(
    r"^BM_(?P<kind>ModalSynth|Baseline_Rotation2x2)/modes:(?P<modes>\d+)/os:(?P<os>\d+)$")
AUDIO_RE = re.compile(r"^BM_StringAudio/(?P<scheme>[A-Za-z0-9_]+)/N:(?P<n>\d+)")
VOLTERRA_RE = re.compile(
    r"^BM_VolterraPianoC4/order:(?P<order>\d)/modes:(?P<modes>\d+)/os:(?P<os>\d+)/N:(?P<n>\d+)$")
VSTRING_RE = re.compile(r"^BM_VolterraValidationString/model:(?P<model>\d)$")
FAMILY_TITLE = {
    "Explicit": "explicit scheme",
    "Implicit": "implicit variational scheme",
    "EnergyMomentum": "energy-momentum scheme",
}
BASELINES = {  # --baseline key: (benchmark name, label, ratio column header)
    "lu6": ("BM_Baseline_Lu6", "6x6 LU solve", "xLU6"),
    "cayley": ("BM_Baseline_Cayley", "Cayley map eval", "xCay"),
}
TO_NS = {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}


def load(paths: list[str]) -> tuple[dict, list[dict]]:
    context: dict = {}
    runs: list[dict] = []
    for path in paths:
        try:
            with (sys.stdin if path == "-" else open(path, encoding="utf-8")) as f:
                data = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            raise SystemExit(f"report.py: cannot read {path}: {e}")
        context = context or data.get("context", {})
        runs.extend(data.get("benchmarks", []))
    return context, runs


def summarise(runs: list[dict]) -> dict[str, dict]:
    """One record per run_name: median aggregate if any, else mean of iterations."""
    medians: dict[str, dict] = {}
    iterations: dict[str, list[dict]] = defaultdict(list)
    for r in runs:
        if r.get("error_occurred"):
            name = r.get("run_name", r["name"])
            medians[name] = {"error": r.get("error_message", "error")}
            continue
        name = r.get("run_name", r["name"])
        if r.get("run_type") == "aggregate":
            if r.get("aggregate_name") == "median":
                medians[name] = r
        else:
            iterations[name].append(r)
    out: dict[str, dict] = {}
    for name, rs in iterations.items():
        mean = dict(rs[0])
        for key in ("cpu_time", "real_time", "items_per_second", "newton_max_iters"):
            vals = [x[key] for x in rs if key in x]
            if vals:
                mean[key] = sum(vals) / len(vals)
        out[name] = mean
    out.update(medians)
    return out


def cpu_ns(r: dict) -> float:
    return r["cpu_time"] * TO_NS[r.get("time_unit", "ns")]


def ns_per_node_step(r: dict) -> float:
    if r.get("items_per_second"):
        return 1e9 / r["items_per_second"]
    return cpu_ns(r) / r["nodes"]


def machine_line(ctx: dict) -> str:
    caches = ", ".join(
        f"L{c['level']}{'d' if c['type'] == 'Data' else ''} {c['size'] // 1024} KiB"
        for c in ctx.get("caches", [])
        if c.get("type") in ("Data", "Unified")
    )
    parts = [
        ctx.get("host_name", "?"),
        f"{ctx.get('num_cpus', '?')} CPUs @ {ctx.get('mhz_per_cpu', '?')} MHz",
    ]
    if caches:
        parts.append(caches)
    if "load_avg" in ctx:
        parts.append("load " + " ".join(f"{x:.2f}" for x in ctx["load_avg"]))
    parts.append(ctx.get("date", ""))
    return "; ".join(p for p in parts if p)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+", help="Google Benchmark JSON files ('-' = stdin)")
    ap.add_argument("--baseline", choices=sorted(BASELINES), default="lu6")
    ap.add_argument("--format", choices=("text", "markdown"), default="text")
    ap.add_argument("--commit", default="", help="commit id to print with the figures")
    args = ap.parse_args()

    ctx, runs = load(args.files)
    recs = summarise(runs)

    tables: dict[str, dict[int, dict[str, dict]]] = defaultdict(lambda: defaultdict(dict))
    wire: dict[str, dict] = {}
    synth: dict[tuple[int, int], dict[str, dict]] = defaultdict(dict)
    audio: dict[str, dict[int, dict]] = defaultdict(dict)
    errors: list[str] = []
    volterra: dict[tuple[int, int, int], dict[int, dict]] = defaultdict(dict)
    vstring: dict[int, dict] = {}
    for name, r in recs.items():
        v = VOLTERRA_RE.match(name) or VSTRING_RE.match(name)
        if v:
            if "error" in r:
                errors.append(f"{name}: {r['error']}")
            elif "order" in v.groupdict():
                volterra[(int(v["n"]), int(v["modes"]), int(v["os"]))][int(v["order"])] = r
            else:
                vstring[int(v["model"])] = r
            continue
        a = AUDIO_RE.match(name)
        if a:
            if "error" in r:
                errors.append(f"{name}: {r['error']}")
            else:
                audio[a["scheme"]][int(a["n"])] = r
            continue
        sm = SYNTH_RE.match(name)
        if sm or name == "BM_ModalSynthPianoC4":
            if "error" in r:
                errors.append(f"{name}: {r['error']}")
            elif sm:
                synth[(int(sm["modes"]), int(sm["os"]))][sm["kind"]] = r
            else:
                synth[(0, 0)]["ModalSynth"] = r
            continue
        w = WIRE_RE.match(name)
        if w:
            if "error" in r:
                errors.append(f"{name}: {r['error']}")
            else:
                wire[w["scheme"]] = r
            continue
        m = STEP_RE.match(name)
        if not m:
            continue
        if "error" in r:
            errors.append(f"{name}: {r['error']}")
            continue
        tables[m["family"]][int(m["n"])][m["map"]] = r
    if not tables and not wire and not synth and not audio and not volterra and not vstring:
        print("report.py: no BM_*Step, BM_SteelWire, BM_ModalSynth or BM_StringAudio results "
              "in the input",
              file=sys.stderr)
        for e in errors:
            print("  " + e, file=sys.stderr)
        return 1

    base_name, base_label, ratio_name = BASELINES[args.baseline]
    base = recs.get(base_name)
    base_ns = cpu_ns(base) if base and "error" not in base else None
    other = [(k, v) for k, v in BASELINES.items() if k != args.baseline]
    others = []
    for _, (nm, label, _) in other:
        r = recs.get(nm)
        if r and "error" not in r:
            others.append(f"{label} {cpu_ns(r):.1f} ns")

    md = args.format == "markdown"
    head = ["machine: " + machine_line(ctx)]
    if args.commit:
        head.insert(0, f"commit {args.commit}")
    if base_ns is not None:
        line = f"baseline: {base_label} {base_ns:.1f} ns"
        if others:
            line += " (also: " + ", ".join(others) + ")"
        head.append(line)
    print(("\n\n" if md else "\n").join(head))
    for family in ("Explicit", "Implicit", "EnergyMomentum"):
        if family in tables:
            print()
            print_step_table(FAMILY_TITLE[family], tables[family], base_ns, ratio_name, md)
    if wire:
        print()
        print_wire_table(wire, md)
    if synth:
        print()
        print_synth_table(synth, md)
    if audio:
        print()
        print_audio_table(audio, base_ns, ratio_name, md)
    if volterra:
        print()
        print_volterra_table(volterra, md)
    if vstring:
        print()
        print_vstring_table(vstring, md)
    for e in errors:
        print("ERROR " + e, file=sys.stderr)
    return 1 if errors else 0


def print_rows(hdr: list[str], rows: list[list[str]], md: bool) -> None:
    if md:
        print("| " + " | ".join(hdr) + " |")
        print("|---|" + "|".join("---:" for _ in hdr[1:]) + "|")
        for cells in rows:
            print("| " + " | ".join(cells) + " |")
    else:
        w = [max(len(h), *(len(c[i]) for c in rows)) for i, h in enumerate(hdr)]
        print(" ".join(h.rjust(w[i]) for i, h in enumerate(hdr)))
        for cells in rows:
            print(" ".join(c.rjust(w[i]) for i, c in enumerate(cells)))


def print_volterra_table(volterra: dict[tuple[int, int, int], dict[int, dict]], md: bool) -> None:
    title = ("order-2 (Volterra) synthesis, piano-c4 (strike, 44.1 kHz): real-time factor "
             "against the modes kept")
    print(f"**{title}**\n" if md else title)
    hdr = ["elements", "modes", "oversampling", "order-2 modes", "terms", "order 1 x real time",
           "order 2 x real time", "order 2 / order 1 (CPU)"]
    rows = []
    for (n, modes, os_) in sorted(volterra, key=lambda k: (-k[0], k[2], k[1] == 0, k[1])):
        row = volterra[(n, modes, os_)]
        r1, r2 = row.get(1), row.get(2)
        if not r1 or not r2:
            continue
        rows.append([str(n), f"{int(r1.get('modes', modes))}", str(os_), f"{int(r2.get('modes2', 0))}",
                     f"{int(r2.get('terms', 0))}", f"{r1['rtf']:.1f}", f"{r2['rtf']:.1f}",
                     f"{r1['rtf'] / r2['rtf']:.1f}"])
    print_rows(hdr, rows, md)
    note = ("order 1 records the velocity at 0.8 L, order 2 the axial bridge force; terms = "
            "quadratic source terms per internal step; x real time = seconds of sound per CPU "
            "second (same run)")
    print(("\n" + note) if md else note)


def print_vstring_table(vstring: dict[int, dict], md: bool) -> None:
    title = ("the validation string of tests/volterra_long_test.cpp (20 elements, 20 periods "
             "at 352.8 kHz): real-time factor of each model")
    print(f"**{title}**\n" if md else title)
    names = {1: "order-1 synthesis", 2: "order-2 synthesis", 0: "full string (energy-momentum)"}
    full = vstring.get(0)
    rows = []
    for model in (1, 2, 0):
        r = vstring.get(model)
        if not r:
            continue
        rows.append([names[model], f"{r['rtf']:.3g}",
                     f"{r['rtf'] / full['rtf']:.0f}" if full else "-"])
    print_rows(["model", "x real time", "x the full string"], rows, md)


def print_wire_table(wire: dict[str, dict], md: bool) -> None:
    title = "steel wire, 0.1 s simulated: time to solution (CPU) and accuracy"
    print(f"**{title}**\n" if md else title)
    ref = wire.get("explicit")
    ref_ms = cpu_ns(ref) / 1e6 if ref else None
    hdr = ["scheme", "dt [s]", "steps", "CPU [ms]", "x explicit", "rel. error"]
    if md:
        print("| " + " | ".join(hdr) + " |")
        print("|---|" + "|".join("---:" for _ in hdr[1:]) + "|")
    else:
        print(f"{'scheme':<16} {'dt [s]':>10} {'steps':>9} {'CPU [ms]':>10} {'x explicit':>10} {'rel.err':>9}")
    for name in ("explicit", "implicit", "energy_momentum"):
        r = wire.get(name)
        if r is None:
            continue
        ms = cpu_ns(r) / 1e6
        ratio = f"{ms / ref_ms:.3f}" if ref_ms else "-"
        cells = [name, f"{r.get('dt', 0):.3g}", f"{int(r.get('steps', 0))}", f"{ms:.0f}", ratio,
                 f"{r.get('rel_error', float('nan')):.2e}"]
        if md:
            print("| " + " | ".join(cells) + " |")
        else:
            print(f"{cells[0]:<16} {cells[1]:>10} {cells[2]:>9} {cells[3]:>10} {cells[4]:>10} {cells[5]:>9}")
    note = ("rel. error = max over 1/44100 s samples of the mid-wire transverse displacement error "
            "vs the explicit scheme at 1/4 of its stable dt, over the peak displacement")
    print(("\n" + note) if md else note)


def print_audio_table(audio: dict[str, dict[int, dict]], base_ns, ratio_name: str,
                      md: bool) -> None:
    title = "nonlinear piano C4 string (strike) at 44.1 kHz: real-time factor"
    print(f"**{title}**\n" if md else title)
    hdr = ["scheme", "N", "dt [us]", "steps/sample", "wall us/sample", "real-time factor",
           "CPU us/sample", "RTF (CPU)"]
    if base_ns is not None:
        hdr.append(f"step {ratio_name}")
    hdr.append("x native")
    if md:
        print("| " + " | ".join(hdr) + " |")
        print("|---|" + "|".join("---:" for _ in hdr[1:]) + "|")
    else:
        print(f"{'scheme':<16} {'N':>5} {'dt [us]':>8} {'steps/smp':>9} {'wall us':>10} {'RTF':>9}"
              f" {'CPU us':>10} {'RTF(CPU)':>9}"
              + (f" {'step ' + ratio_name:>12}" if base_ns is not None else "") + f" {'x native':>9}")
    for scheme in ("energy_momentum", "energy_momentum_ceres", "implicit"):
        for n in sorted(audio.get(scheme, {})):
            r = audio[scheme][n]
            ns = r["real_time"] * TO_NS[r.get("time_unit", "ns")]
            cpu = cpu_ns(r)
            sps = r.get("steps_per_sample", 1)
            sample_ns = 1e9 / 44100
            cells = [scheme, f"{n}", f"{1e6 * r.get('dt', 0):.3f}", f"{int(sps)}", f"{ns / 1e3:.1f}",
                     f"{r.get('real_time_factor', float('nan')):.3g}", f"{cpu / 1e3:.1f}",
                     f"{sample_ns / cpu:.3g}"]
            if base_ns is not None:
                cells.append(f"{cpu / sps / base_ns:.0f}")
            native = audio.get("energy_momentum", {}).get(n) if scheme.endswith("_ceres") else None
            cells.append(f"{cpu / cpu_ns(native):.1f}" if native else "-")
            if md:
                print("| " + " | ".join(cells) + " |")
            else:
                print(f"{cells[0]:<16} {cells[1]:>5} {cells[2]:>8} {cells[3]:>9} {cells[4]:>10} "
                      f"{cells[5]:>9} {cells[6]:>10} {cells[7]:>9}"
                      + (f" {cells[8]:>12}" if base_ns is not None else "") + f" {cells[-1]:>9}")
    note = ("real-time factor = seconds of sound per second of wall time (> 1: faster than real "
            "time; RTF (CPU) the same per CPU second, less sensitive to a loaded machine); the "
            "implicit scheme runs at 16 steps per sample, below its stability limit "
            "2 sqrt(rho J2 / T) = 1.56 us on this string; step " + ratio_name + " = CPU time per "
            "step over the baseline's; x native = CPU time of the Ceres solver over the native "
            "Newton at the same N, same run")
    print(("\n" + note) if md else note)


def print_synth_table(synth: dict[tuple[int, int], dict[str, dict]], md: bool) -> None:
    title = "modal synthesis at 44.1 kHz (strike, one velocity pickup): real-time factor"
    print(f"**{title}**\n" if md else title)
    hdr = ["modes", "oversampling", "x real time", "ns/mode-step", "2x2 rotation ns", "x rotation"]
    if md:
        print("| " + " | ".join(hdr) + " |")
        print("|---|" + "|".join("---:" for _ in hdr[1:]) + "|")
    else:
        print(f"{'modes':>14} {'os':>3} {'x real time':>12} {'ns/mode-step':>13} {'rot. ns':>8} {'x rot.':>7}")
    for key in sorted(synth, key=lambda k: (k == (0, 0), k)):
        row = synth[key]
        r = row.get("ModalSynth")
        if r is None:
            continue
        b = row.get("Baseline_Rotation2x2")
        ns = r.get("ns_per_mode_step", float("nan"))
        bns = b.get("ns_per_mode_step") if b else None
        label = f"piano-c4 ({int(r.get('modes', 0))})" if key == (0, 0) else str(key[0])
        os_ = "1" if key == (0, 0) else str(key[1])
        cells = [label, os_, f"{r.get('rtf', float('nan')):.1f}", f"{ns:.2f}",
                 f"{bns:.2f}" if bns else "-", f"{ns / bns:.2f}" if bns else "-"]
        if md:
            print("| " + " | ".join(cells) + " |")
        else:
            print(f"{cells[0]:>14} {cells[1]:>3} {cells[2]:>12} {cells[3]:>13} {cells[4]:>8} {cells[5]:>7}")
    note = ("x real time = seconds of sound per CPU second (Google Benchmark rate counters use CPU "
            "time); x rotation = CPU time per mode-step over that of a plain loop of the same count "
            "of 2x2 rotations and output dot products (BM_Baseline_Rotation2x2, same run)")
    print(("\n" + note) if md else note)


def print_step_table(title: str, table: dict[int, dict[str, dict]], base_ns, ratio_name: str,
                     md: bool) -> None:
    maps = sorted({mp for row in table.values() for mp in row}, key=lambda s: (s != "cayley", s))
    title += ", CPU time per node-step"
    print(f"**{title}**\n" if md else title)
    ratio_hdr = ratio_name if base_ns is not None else ""
    has_iters = any("newton_max_iters" in r or "newton_iters" in r
                    for row in table.values() for r in row.values())
    # The reference solver's columns (cayley_ceres, cayley_tinysolver) against the native cayley.
    ref_maps = [mp for mp in maps if mp.startswith("cayley_")]
    if md:
        hdr = ["N", "nodes"]
        for mp in maps:
            hdr.append(f"{mp} ns/node-step")
            if base_ns is not None:
                hdr.append(f"{mp} {ratio_hdr}")
            if has_iters:
                hdr.append(f"{mp} Newton")
        if "cayley" in maps and "exp" in maps:
            hdr.append("exp/cayley")
        for mp in ref_maps:
            hdr.append(f"{mp[len('cayley_'):]}/native")
        print("| " + " | ".join(hdr) + " |")
        print("|" + "|".join("---:" for _ in hdr) + "|")
    else:
        cols = "     N  nodes"
        for mp in maps:
            cols += f" | {mp + ' ns':>10}" + (f" {ratio_hdr:>6}" if base_ns is not None else "")
            cols += f" {'newton':>6}" if has_iters else ""
        if "cayley" in maps and "exp" in maps:
            cols += " | exp/cay"
        for mp in ref_maps:
            cols += f" | {mp[len('cayley_'):] + '/nat':>10}"
        print(cols)
        print("-" * len(cols))

    for n in sorted(table):
        row = table[n]
        nodes = next(iter(row.values())).get("nodes", n + 1)
        cells = [f"{n}", f"{int(nodes)}"]
        text = f"{n:6d} {int(nodes):6d}"
        for mp in maps:
            r = row.get(mp)
            if r is None:
                cells += ["-"] * (1 + (base_ns is not None) + has_iters)
                text += f" | {'-':>10}" + (f" {'-':>6}" if base_ns is not None else "")
                text += f" {'-':>6}" if has_iters else ""
                continue
            v = ns_per_node_step(r)
            cells.append(f"{v:.1f}")
            text += f" | {v:10.1f}"
            if base_ns is not None:
                cells.append(f"{v / base_ns:.1f}")
                text += f" {v / base_ns:6.1f}"
            if has_iters:
                it = r.get("newton_max_iters", r.get("newton_iters"))
                cells.append(f"{it:.2f}" if it is not None else "-")
                text += f" {it:6.2f}" if it is not None else f" {'-':>6}"
        if "cayley" in maps and "exp" in maps:
            if "cayley" in row and "exp" in row:
                q = ns_per_node_step(row["exp"]) / ns_per_node_step(row["cayley"])
                cells.append(f"{q:.2f}")
                text += f" | {q:7.2f}"
            else:
                cells.append("-")
                text += f" | {'-':>7}"
        for mp in ref_maps:
            if mp in row and "cayley" in row:
                q = ns_per_node_step(row[mp]) / ns_per_node_step(row["cayley"])
                cells.append(f"{q:.1f}")
                text += f" | {q:10.1f}"
            else:
                cells.append("-")
                text += f" | {'-':>10}"
        print(("| " + " | ".join(cells) + " |") if md else text)

    if has_iters:
        note = ("newton = mean over steps of the solver iterations (explicit: the largest "
                "per-node Newton count; coupled schemes: iterations of the step's solve, "
                "Newton or, for *_ceres, Levenberg-Marquardt); <solver>/native = CPU time of "
                "the reference solver over the native one, same map, same run")
        print(("\n" + note) if md else note)


if __name__ == "__main__":
    sys.exit(main())
