#!/usr/bin/python3
"""The precision sweep on the hard cases (docs/numerics.md, "Hard cases").

    python3 host/scripts/hard_cases.py [--ercube build/host/ercube] [--out out/hard_cases]
                                       [--cases fog,thin-shell,...] [--profiles default,alpha_bits=12,...]

Renders every hard case of traces/scenes/hard/ with the golden model (bit-exact with the array, so
its error is the array's) at every datapath profile: the defaults, each width moved alone, the
VolumePro-like widths and pre-integrated classification, each against the reference (which sees
the volume at 16 bits, so that voxel_bits count). Writes OUT/results.csv (one row a run) and
OUT/table.md (rmse, case by profile). Resumes: a run whose report.json exists is read, not rerun.
About 6 minutes on 2 cores.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CASES = ["fog", "thin-shell", "mri-soft-tissue", "ct12", "long-sight"]

# name -> -p overrides. One width at a time around the defaults (docs/numerics.md, section 1),
# then combinations.
PROFILES = {"default": []}
for key, values in [("voxel_bits", [10, 12, 16]), ("weight_bits", [4, 6, 10, 12]), ("color_bits", [6, 10, 12]),
                    ("alpha_bits", [6, 10, 12, 14]), ("buffer_bits", [12, 20, 24]), ("normal_bits", [3, 7])]:
    for v in values:
        PROFILES[f"{key}={v}"] = [f"datapath.{key}={v}"]
PROFILES["a12 c10"] = ["datapath.alpha_bits=12", "datapath.color_bits=10"]
PROFILES["v12 a12 c12 b20"] = ["datapath.voxel_bits=12", "datapath.alpha_bits=12", "datapath.color_bits=12",
                               "datapath.buffer_bits=20"]
for p in [6, 8, 10]:
    PROFILES[f"preint {p}"] = ['render.classification="preintegrated"', f"datapath.preint_bits={p}"]
PROFILES["preint 8 a12 c10"] = ['render.classification="preintegrated"', "datapath.alpha_bits=12", "datapath.color_bits=10"]


def run(ercube, case, profile, out):
    folder = os.path.join(out, "runs", case, profile.replace(" ", "_").replace(",", "").replace("=", ""))
    report = os.path.join(folder, "report.json")
    if not os.path.exists(report):
        args = [ercube, "render", os.path.join(ROOT, "traces", "scenes", "hard", case + ".toml"), "--reference",
                "--out", folder]
        for o in PROFILES[profile]:
            args += ["-p", o]
        done = subprocess.run(args, capture_output=True, text=True)
        if done.returncode != 0:
            return {"case": case, "profile": profile, "error": done.stderr.strip().splitlines()[-1]}
    with open(report) as f:
        r = json.load(f)
    return {"case": case, "profile": profile, "rmse": r["error"]["rmse"], "max_abs": r["error"]["max_abs"],
            "samples": r["samples_total"], "golden_seconds": r["seconds"],
            "lut_lost_opacity_fraction": r["lut_lost_opacity_fraction"], "error": ""}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ercube", default=os.path.join(ROOT, "build", "host", "ercube"))
    ap.add_argument("--out", default="out/hard_cases")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--profiles", default=",".join(PROFILES))
    a = ap.parse_args()
    cases = a.cases.split(",")
    profiles = [p for p in PROFILES if p in a.profiles.split(",")]
    for c in cases:
        if c not in CASES:
            sys.exit(f"hard_cases.py: --cases: unknown case '{c}' (expected some of {', '.join(CASES)})")
    if not os.access(a.ercube, os.X_OK):
        sys.exit(f"hard_cases.py: --ercube: {a.ercube} is not an executable (build first)")
    os.makedirs(a.out, exist_ok=True)
    rows, t0 = [], time.time()
    total = len(cases) * len(profiles)
    for c in cases:
        for p in profiles:
            rows.append(run(a.ercube, c, p, a.out))
            if sys.stderr.isatty():
                print(f"\rhard_cases: {len(rows)}/{total} runs, {time.time() - t0:.0f} s", end="", file=sys.stderr)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    fields = ["case", "profile", "rmse", "max_abs", "samples", "golden_seconds", "lut_lost_opacity_fraction", "error"]
    with open(os.path.join(a.out, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in fields})
    by = {(r["case"], r["profile"]): r for r in rows}
    lines = ["| profile | " + " | ".join(cases) + " |", "|---" * (len(cases) + 1) + "|"]
    for p in profiles:
        cells = []
        for c in cases:
            r = by[(c, p)]
            cells.append("error" if r["error"] else f"{r['rmse']:.2f}")
        lines.append(f"| {p} | " + " | ".join(cells) + " |")
    with open(os.path.join(a.out, "table.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))
    failed = [r for r in rows if r["error"]]
    for r in failed:
        print(f"hard_cases: {r['case']} {r['profile']}: {r['error']}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
