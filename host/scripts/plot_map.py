#!/usr/bin/python3
"""The map of speed against error (docs/exploration.md, "Which method for which view"): one Pareto
plot of samples against rmse per scene class, and a markdown table per class, from the
results.csv files of the sweeps in traces/sweeps/map/ (host/scripts/speed_error_map.sh runs them).

    /usr/bin/python3 host/scripts/plot_map.py OUT_DIR IMG_DIR

OUT_DIR holds one folder per scene class (OUT_DIR/<class>/results.csv); IMG_DIR receives
<class>.png. The tables go to stdout. Needs matplotlib (Debian's python3-matplotlib).
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {
    "under": ("tab:blue", "o"), "over": ("tab:orange", "s"), "er": ("tab:green", "^"), "er-f2b": ("tab:olive", "v"),
    "er-image": ("tab:red", "*"), "er-image-f2b": ("tab:pink", "P"), "novins": ("tab:purple", "D"),
    "er-box": ("tab:gray", "x"),
}
CLASSES = ["blob", "checker", "magnified", "flythrough", "mri"]


def load(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if not r.get("error")]
    for r in rows:
        r["samples"] = int(r["samples"])
        r["rmse"] = float(r["rmse"])
        r["rate"] = float(r["render.base_rate"])
    return rows


def pareto(rows):
    """The points no other point beats on both samples and rmse."""
    front = []
    for r in rows:
        if not any(o["samples"] <= r["samples"] and o["rmse"] <= r["rmse"] and
                   (o["samples"] < r["samples"] or o["rmse"] < r["rmse"]) for o in rows):
            front.append(r)
    return sorted(front, key=lambda r: r["samples"])


def cell(r, key, fmt):
    v = r.get(key, "")
    return fmt.format(float(v)) if v not in ("", None) else "—"


def main():
    out, img = sys.argv[1], sys.argv[2]
    os.makedirs(img, exist_ok=True)
    for c in CLASSES:
        path = os.path.join(out, c, "results.csv")
        if not os.path.exists(path):
            print(f"plot_map: no {path}, skipped", file=sys.stderr)
            continue
        rows = load(path)
        front = pareto(rows)
        fig, ax = plt.subplots(figsize=(6, 4))
        for m in sorted({r["method"] for r in rows}):
            pts = sorted((r for r in rows if r["method"] == m), key=lambda r: r["rate"])
            colour, marker = STYLE.get(m, ("black", "."))
            ax.plot([p["samples"] for p in pts], [p["rmse"] for p in pts], marker=marker, color=colour, label=m,
                    ms=9 if marker == "*" else 6, lw=0.8)
            for p in pts:
                ax.annotate(f"{p['rate']:g}", (p["samples"], p["rmse"]), fontsize=6, xytext=(3, 3),
                            textcoords="offset points")
        ax.plot([p["samples"] for p in front], [p["rmse"] for p in front], "k--", lw=0.8, label="Pareto front")
        ax.set(xscale="log", xlabel="samples", ylabel="rmse against the Gaussian reference (0..255)",
               title=f"{c}: speed against error (labels: base_rate)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(img, f"{c}.png"), dpi=90)
        plt.close(fig)
        print(f"\n**{c}** ({len(rows)} points)\n")
        print("| method | base_rate | samples | array cycles (P = 16) | golden s | rmse | on the front |")
        print("|---|---:|---:|---:|---:|---:|---|")
        for r in sorted(rows, key=lambda r: (r["method"], r["rate"])):
            print(f"| {r['method']} | {r['rate']:g} | {r['samples']:,} | {cell(r, 'cycles', '{:,.0f}')} | "
                  f"{cell(r, 'golden_seconds', '{:.3f}')} | {r['rmse']:.3f} | {'yes' if r in front else ''} |")


if __name__ == "__main__":
    main()
