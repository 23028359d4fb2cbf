"""Figure of the x-face check of a band set: per band, min of V over every axis but x_rel, against x_rel,
with the zero level and the x_rel faces marked (the unsafe set stays off a face where the curve is > 0
there; ``reachability.bands.x_face_check``).

Usage: python benchmarks/plot_band_faces.py [--preset bands-cheap] [--out benchmarks/figures/band_x_faces.png]
Reads the band caches of the cache folder (``WEAVING_COSIM_CACHE_DIR``); builds nothing.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from weaving_cosim.atomic import atomic_write  # noqa: E402
from weaving_cosim.reachability.band_build import load_band_set  # noqa: E402
from weaving_cosim.reachability.bands import get_band_set, x_face_check  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--preset", default="bands-cheap")
    ap.add_argument("--out", default="benchmarks/figures/band_x_faces.png")
    args = ap.parse_args()
    banded = load_band_set(args.preset, build=False)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for band, vf in zip(get_band_set(args.preset).bands, banded.bands):
        x = vf.grid.axis(0)
        profile = vf.values.reshape(vf.grid.shape[0], -1).min(axis=1)
        check = x_face_check(vf.values, vf.grid)
        line, = ax.plot(x, profile, "o-", ms=3, label=f"{band.label} m/s: faces +-{vf.grid.hi[0]:.1f} m, "
                                                         f"{'clear' if check['ok'] else 'TOUCHED'}")
        ax.axvline(x[0], color=line.get_color(), lw=0.7, ls=":")
        ax.axvline(x[-1], color=line.get_color(), lw=0.7, ls=":")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("x_rel [m] (human ahead > 0)")
    ax.set_ylabel("min V over the other axes [m]")
    ax.set_title(f"{args.preset}: the unsafe set (V <= 0) against the x_rel faces (dotted)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write(args.out, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    print(args.out, np.round([vf.grid.hi[0] for vf in banded.bands], 1).tolist())


if __name__ == "__main__":
    main()
