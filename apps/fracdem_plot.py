#!/usr/bin/python3
"""Plots every time series of a fracdem run against time.

Usage: /usr/bin/python3 apps/fracdem_plot.py runs/<case> [--out DIR]

Reads <run>/result.h5 (written by fracdem::io::ResultWriter) and writes one PNG per series,
<name>.png, into the run directory (or --out), plus energies.png with every energy_* series on
one set of axes, so that the energy balance can be judged at a glance. Needs Debian's
python3-h5py and python3-matplotlib, hence the system Python.
"""

import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")  # no display on a compute node
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_series(path):
    with h5py.File(path, "r") as f:
        if "series" not in f:
            raise SystemExit(f"{path} has no /series group: not a fracdem result file")
        series = {name: np.asarray(ds[()], dtype=float) for name, ds in f["series"].items()}
    if "time" not in series:
        raise SystemExit(f"{path}: /series has no 'time' to plot against")
    return series


def plot_one(time, values, name, out_dir):
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(time, values, lw=1.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(name)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    path = os.path.join(out_dir, f"{name}.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_energies(time, series, out_dir):
    energies = {k: v for k, v in series.items() if k.startswith("energy_")}
    if not energies:
        return None
    fig, ax = plt.subplots(figsize=(7.2, 4.5))
    for name, values in sorted(energies.items()):
        ax.plot(time, values, lw=1.2, label=name[len("energy_"):])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy [J]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    path = os.path.join(out_dir, "energies.png")
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="run directory holding result.h5")
    parser.add_argument("--out", help="directory for the PNG files (default: the run directory)")
    args = parser.parse_args(argv)

    result = os.path.join(args.run, "result.h5")
    if not os.path.isfile(result):
        hint = " (result.h5.tmp exists: the run did not finish)" if os.path.isfile(
            result + ".tmp") else ""
        raise SystemExit(f"no {result}{hint}")
    out_dir = args.out or args.run
    os.makedirs(out_dir, exist_ok=True)

    series = read_series(result)
    time = series["time"]
    written = []
    for name, values in series.items():
        if name == "time":
            continue
        if values.shape != time.shape:
            raise SystemExit(f"{result}: series '{name}' has {values.size} values, "
                             f"time has {time.size}")
        written.append(plot_one(time, values, name, out_dir))
    energy = plot_energies(time, series, out_dir)
    if energy:
        written.append(energy)
    print(f"wrote {len(written)} plots to {out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
