#!/usr/bin/python3
"""Trend plots of a fracdem sweep: each headline result against each swept key.

Usage: fracdem_sweep_plot.py SWEEP_DIR   (run by `fracdem sweep` and `fracdem sweep --collect`)

Reads SWEEP_DIR/sweep.json (the studies and their keys) and SWEEP_DIR/sweep.csv, and writes one
figure per study and swept key, trend_<study>_<key>.png: one panel per headline result (a
number of summary.json outside its arrays: aperture_mean_m, energy.kinetic) that varies within
the study. In a
study of several keys, each combination of the other keys is its own line. Only completed cases
are drawn. When the cases' summaries have `levels` (the fracture cell: one per closure stress),
levels_<study>.png draws each level result against the closure stress, one line per case.
Each PNG is written under a temporary name and renamed.
"""
import csv
import json
import math
import os
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")
MAX_PANELS = 16


def axis_values(texts):
    """Numbers and their common unit when every value is '<number> [unit]', else None."""
    nums, units = [], set()
    for t in texts:
        m = NUMBER.match(t)
        if not m:
            return None, None
        nums.append(float(m.group(1)))
        units.add(m.group(2))
    return (nums, units.pop()) if len(units) == 1 else (None, None)


def number(text):
    try:
        v = float(text)
    except ValueError:
        return math.nan
    return v


def save(fig, path):
    """Into a new file of this process (a link planted at the temporary name is removed, never
    followed), then renamed: a reader sees the earlier figure or the whole new one."""
    tmp = path + ".tmp"
    try:
        os.unlink(tmp)
    except FileNotFoundError:
        pass
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    with os.fdopen(fd, "wb") as f:
        fig.savefig(f, format="png", dpi=90)
    os.replace(tmp, path)


def safe(name):
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", name).strip("-") or "x"


def main(folder):
    with open(os.path.join(folder, "sweep.json")) as f:
        manifest = json.load(f)
    with open(os.path.join(folder, "sweep.csv"), newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = [dict(zip(header, r)) for r in reader]
    results = header[header.index("status") + 1:]
    headline = [c for c in results if "[" not in c]
    written = 0
    for study in manifest["studies"]:
        keys = [a["key"] for a in study["axes"]]
        done = [r for r in rows if r["study"] == study["name"] and r["status"] == "completed"]
        if not done:
            continue
        for key in keys:
            order = [v for a in study["axes"] if a["key"] == key for v in a["values"]]
            order = [v[1:-1] if v.startswith('"') and v.endswith('"') else v for v in order]
            nums, unit = axis_values(order)
            position = dict(zip(order, nums if nums else range(len(order))))
            others = [k for k in keys if k != key]
            groups = {}
            for r in done:
                groups.setdefault(tuple(r[k] for k in others), []).append(r)
            panels = []
            for c in headline:
                vals = [number(r.get(c, "")) for r in done]
                finite = [v for v in vals if math.isfinite(v)]
                if len(set(finite)) > 1:
                    panels.append(c)
            panels = panels[:MAX_PANELS]
            if not panels:
                continue
            ncol = min(4, len(panels))
            nrow = (len(panels) + ncol - 1) // ncol
            fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.9 * nrow), squeeze=False)
            for ax, c in zip(axes.flat, panels):
                for group, members in groups.items():
                    pts = sorted((position[r[key]], number(r.get(c, ""))) for r in members
                                 if r[key] in position)
                    label = ", ".join(f"{k}={v}" for k, v in zip(others, group)) or None
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=label)
                ax.set_title(c, fontsize=9)
                ax.grid(True, alpha=0.3)
                if not nums:
                    ax.set_xticks(range(len(order)))
                    ax.set_xticklabels(order, fontsize=8, rotation=30)
                if others and len(groups) > 1:
                    ax.legend(fontsize=6)
            for ax in list(axes.flat)[len(panels):]:
                ax.set_visible(False)
            for ax in axes[-1]:
                ax.set_xlabel(key + (f" [{unit}]" if unit else ""), fontsize=8)
            fig.suptitle(f"sweep {manifest['name']}, study {study['name']}: results against {key}")
            fig.tight_layout()
            path = os.path.join(folder, f"trend_{safe(study['name'])}_{safe(key)}.png")
            save(fig, path)
            plt.close(fig)
            written += 1
    written += level_plots(folder, manifest, header, rows)
    print(f"plots       {written} trend figure{'s' if written != 1 else ''} in {folder}")


LEVEL = re.compile(r"^levels\[([^\]]+)\]\.([^\[]+)$")


def level_plots(folder, manifest, header, rows):
    """levels_<study>.png: each level result (summary.json `levels`, one per closure stress)
    against the level's closure stress, one line per case of the study."""
    fields, labels = [], []
    for c in header:
        m = LEVEL.match(c)
        if m:
            if m.group(2) not in fields:
                fields.append(m.group(2))
            if m.group(1) not in labels:
                labels.append(m.group(1))
    if "closure_stress_Pa" not in fields:
        return 0
    written = 0
    for study in manifest["studies"]:
        keys = [a["key"] for a in study["axes"]]
        done = [r for r in rows if r["study"] == study["name"] and r["status"] == "completed"]
        panels = []
        for f in fields:
            if f in ("closure_stress_Pa", "stage", "quasi_static"):
                continue
            vals = {number(r.get(f"levels[{lb}].{f}", "")) for r in done for lb in labels}
            if len({v for v in vals if math.isfinite(v)}) > 1:
                panels.append(f)
        panels = panels[:MAX_PANELS]
        if not done or not panels:
            continue
        ncol = min(4, len(panels))
        nrow = (len(panels) + ncol - 1) // ncol
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 2.9 * nrow), squeeze=False)
        for ax, f in zip(axes.flat, panels):
            for r in done:
                pts = [(number(r.get(f"levels[{lb}].closure_stress_Pa", "")) / 1e6,
                        number(r.get(f"levels[{lb}].{f}", ""))) for lb in labels]
                pts = [p for p in pts if math.isfinite(p[0]) and math.isfinite(p[1])]
                label = ", ".join(f"{k.split('.')[-1]}={r[k]}" for k in keys)
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=label)
            ax.set_title(f, fontsize=9)
            ax.grid(True, alpha=0.3)
            if len(done) > 1:
                ax.legend(fontsize=6)
        for ax in list(axes.flat)[len(panels):]:
            ax.set_visible(False)
        for ax in axes[-1]:
            ax.set_xlabel("closure stress [MPa]", fontsize=8)
        fig.suptitle(f"sweep {manifest['name']}, study {study['name']}: levels against closure "
                     "stress")
        fig.tight_layout()
        save(fig, os.path.join(folder, f"levels_{safe(study['name'])}.png"))
        plt.close(fig)
        written += 1
    return written


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
