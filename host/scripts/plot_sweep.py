#!/usr/bin/python3
"""Plots of an `ercube sweep` results.csv (docs/exploration.md).

    /usr/bin/python3 host/scripts/plot_sweep.py DIR/results.csv [--kind KIND] [--out FILE.png]

KIND is one of eye, pareto, scaling, stalls; without --kind it is picked from the swept columns:
camera.eye -> eye, arch.pes -> scaling, datapath.* -> pareto, arch.link_width/arch.memory_latency
-> stalls. Needs matplotlib (Debian's python3-matplotlib: run with /usr/bin/python3).
"""
import argparse
import csv
import math
import os
import sys

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

METHOD_STYLE = {"under": ("tab:blue", "o"), "over": ("tab:orange", "s"), "er": ("tab:green", "^"), "er-f2b": ("tab:red", "v")}


def load(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    ok = [r for r in rows if not r.get("error")]
    if len(ok) < len(rows):
        print(f"plot_sweep: skipping {len(rows) - len(ok)} failed point(s)", file=sys.stderr)
    return ok


def num(r, k, default=float("nan")):
    try:
        return float(r[k])
    except (KeyError, ValueError, TypeError):
        return default


def swept_keys(rows, path):
    # Swept columns sit between "id" and "method" in results.csv.
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    return header[header.index("id") + 1 : header.index("method")]


def pick_kind(keys):
    if "camera.eye" in keys:
        return "eye"
    if "arch.link_width" in keys or "arch.memory_latency" in keys:
        return "stalls"
    if any(k.startswith("datapath.") for k in keys):
        return "pareto"
    if "arch.pes" in keys:
        return "scaling"
    raise SystemExit(f"plot_sweep: cannot pick a plot from the swept columns {keys}; give --kind")


def plot_eye(rows, out):
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for m in sorted({r["method"] for r in rows}):
        rs = sorted((r for r in rows if r["method"] == m), key=lambda r: num(r, "eye_distance"))
        c, mk = METHOD_STYLE.get(m, ("k", "x"))
        x = [num(r, "eye_distance") for r in rs]
        ax[0].plot(x, [num(r, "cycles") for r in rs], marker=mk, color=c, label=m)
        ax[1].plot(x, [num(r, "rmse") for r in rs], marker=mk, color=c, label=m)
    ax[0].set_xscale("log")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("eye distance to the volume centre (voxels)")
    ax[0].set_ylabel("cycles per frame")
    ax[0].set_title("cycles per frame (right axis: frames/s at 100 MHz)")
    clock = 100e6
    inv = lambda v: clock / np.maximum(np.asarray(v, dtype=float), 1e-9)
    sec = ax[0].secondary_yaxis("right", functions=(inv, inv))
    sec.set_ylabel("frames/s at 100 MHz")
    ax[1].set_xscale("log")
    ax[1].set_xlabel("eye distance to the volume centre (voxels)")
    ax[1].set_ylabel("RMSE against the reference (8-bit units)")
    ax[1].set_title("image error")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        a.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def pareto(points):
    front, best = [], float("inf")
    for x, y, r in sorted(points, key=lambda p: (p[0], p[1])):
        if y < best:
            front.append((x, y, r))
            best = y
    return front


def plot_pareto(rows, out):
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.4))
    for i, (xk, xl) in enumerate([("cycles", "cycles per frame"), ("energy_uj_per_frame", "energy per frame (uJ)")]):
        allpts = []
        for m in sorted({r["method"] for r in rows}):
            rs = [r for r in rows if r["method"] == m]
            c, mk = METHOD_STYLE.get(m, ("k", "x"))
            ax[i].scatter([num(r, xk) for r in rs], [num(r, "rmse") for r in rs], color=c, marker=mk, label=m, alpha=0.75)
            allpts += [(num(r, xk), num(r, "rmse"), r) for r in rs]
        f = pareto(allpts)
        ax[i].plot([p[0] for p in f], [p[1] for p in f], "k--", lw=1, label="Pareto front")
        for x, y, r in f:
            lab = "w{} c{} a{} b{}".format(*(r.get("datapath." + k, "?") for k in ("weight_bits", "color_bits", "alpha_bits", "buffer_bits")))
            ax[i].annotate(lab, (x, y), fontsize=6, xytext=(3, 3), textcoords="offset points")
        ax[i].set_xlabel(xl)
        ax[i].set_ylabel("RMSE against the reference")
        ax[i].set_yscale("log")
        ax[i].grid(True, which="both", alpha=0.3)
        ax[i].legend(fontsize=8)
    ax[0].set_title("error vs cycles (w/c/a/b = weight/colour/alpha/buffer bits)")
    ax[1].set_title("error vs energy")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_scaling(rows, out):
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for m in sorted({r["method"] for r in rows}):
        rs = sorted((r for r in rows if r["method"] == m), key=lambda r: num(r, "pes"))
        c, mk = METHOD_STYLE.get(m, ("k", "x"))
        P = [num(r, "pes") for r in rs]
        ax[0].plot(P, [num(r, "cycles") for r in rs], marker=mk, color=c, label=f"{m}: cycles")
        ideal = num(rs[0], "cycles") * P[0]
        ax[0].plot(P, [ideal / p for p in P], ":", color=c, label=f"{m}: ideal cycles(1)/P")
        ax[1].plot(P, [num(r, "samples_per_pe_cycle") for r in rs], marker=mk, color=c, label=m)
    for a in ax:
        a.set_xscale("log", base=2)
        a.set_xlabel("PEs (P)")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_yscale("log")
    ax[0].set_ylabel("cycles per frame")
    ax[0].set_title("cycles")
    ax[1].set_ylabel("samples / (P x cycles)")
    ax[1].set_ylim(0, 1.05)
    ax[1].set_title("efficiency")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_stalls(rows, out):
    causes = sorted({k for r in rows for k in r if k.startswith("stall.") and num(r, k, 0) > 0})
    # Keep the causes that matter somewhere (>= 1% of P x cycles at some point).
    def frac(r, k):
        return num(r, k, 0) / (num(r, "pes") * num(r, "cycles"))
    causes = [k for k in causes if max(frac(r, k) for r in rows) >= 0.01] or causes
    lw = sorted({int(num(r, "arch.link_width")) for r in rows if "arch.link_width" in r and r["arch.link_width"]})
    ml = sorted({int(num(r, "arch.memory_latency")) for r in rows if "arch.memory_latency" in r and r["arch.memory_latency"]})
    fig, axes = plt.subplots(1, max(1, len(lw)), figsize=(3.4 * max(1, len(lw)) + 1.5, 4.2), sharey=True, squeeze=False)
    cmap = plt.get_cmap("tab20")
    for j, w in enumerate(lw or [None]):
        a = axes[0][j]
        rs = sorted((r for r in rows if w is None or int(num(r, "arch.link_width")) == w), key=lambda r: num(r, "arch.memory_latency", 0))
        x = list(range(len(rs)))
        bottom = [0.0] * len(rs)
        for ci, k in enumerate(causes):
            v = [frac(r, k) for r in rs]
            a.bar(x, v, bottom=bottom, color=cmap(ci % 20), label=k[len("stall."):])
            bottom = [b + y for b, y in zip(bottom, v)]
        a.set_xticks(x)
        a.set_xticklabels([r.get("arch.memory_latency", "") for r in rs])
        a.set_xlabel("memory latency (cycles)")
        a.set_title(f"link width {w}" if w is not None else "")
        for xi, r in zip(x, rs):
            a.annotate(f"{int(num(r, 'cycles') / 1000)}k", (xi, bottom[xi]), ha="center", fontsize=7, xytext=(0, 2), textcoords="offset points")
    axes[0][0].set_ylabel("stall cycles / (P x cycles), stacked by cause")
    axes[0][-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.suptitle("stall breakdown (labels: cycles per frame)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv")
    ap.add_argument("--kind", choices=["eye", "pareto", "scaling", "stalls"])
    ap.add_argument("--out", help="PNG file (default: next to the CSV, <kind>.png)")
    a = ap.parse_args()
    rows = load(a.csv)
    if not rows:
        raise SystemExit(f"plot_sweep: {a.csv}: no successful points")
    kind = a.kind or pick_kind(swept_keys(rows, a.csv))
    out = a.out or os.path.join(os.path.dirname(os.path.abspath(a.csv)), f"{kind}.png")
    {"eye": plot_eye, "pareto": plot_pareto, "scaling": plot_scaling, "stalls": plot_stalls}[kind](rows, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
