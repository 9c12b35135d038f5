"""The README's Fig. 4 measure plot: each measure against the rock height, for both sweeps and both
buoyancy models, with the spread of a second seed and a second window length as the noise.

    python docs/fig4_measures.py runs/fig4 docs/img/fig4-measures.png

reads the sweep directories that the README's commands write under runs/fig4 (``<sweep>-<model>``,
``<sweep>-<model>-seed1`` and ``<sweep>-<model>-10ms`` for the sweeps s60 and w110) and prints the
table the README shows.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

ONE_VOXEL = 500.0 * 5.0**3  # visible_density x the default voxel volume [m3]
MEASURES = (
    ("soaring_height", "soaring height along the face [m]", False, 1.0),
    ("crest_transport", "visible cloud over the crest [visible voxels]", True, 1.0 / ONE_VOXEL),
    ("beyond_crest_share", "visible share beyond the crest [1]", True, 1.0),
    ("lee_circulation", "lee circulation [m2 s-1]", False, 1.0),
)


def rows(path: Path) -> list[dict]:
    if not (path / "measures.csv").exists():
        return []
    with open(path / "measures.csv") as f:
        return [r for r in csv.DictReader(f) if r["status"] == "completed"]


def series(root: Path, sweep: str, model: str, suffix: str = ""):
    """(heights, {measure: values}) of one sweep directory."""
    found = rows(root / f"{sweep}-{model}{suffix}")
    heights = [float(r["components.terrain.params.rock.height"]) for r in found]
    return heights, {m: [float(r[f"measures.{m}"]) * scale for r in found] for m, _, _, scale in MEASURES}


def main(root: str, out: str) -> None:
    root = Path(root)
    fig, axes = plt.subplots(1, len(MEASURES), figsize=(4.2 * len(MEASURES), 3.6), dpi=120)
    styles = {
        ("s60", "balanced"): ("C0", "o-"),
        ("s60", "paper"): ("C1", "o--"),
        ("w110", "balanced"): ("C2", "s-"),
        ("w110", "paper"): ("C3", "s--"),
    }
    for (sweep, model), (color, style) in styles.items():
        heights, values = series(root, sweep, model)
        if not heights:
            continue
        others = [series(root, sweep, model, s)[1] for s in ("-seed1", "-10ms")]
        label = f"{'slope 60°' if sweep == 's60' else 'top 110 m'}, {model}"
        for ax, (name, title, log, _) in zip(axes, MEASURES):
            ax.plot(heights, values[name], style, color=color, label=label)
            for other in others:
                if len(other.get(name, [])) == len(heights):
                    ax.plot(heights, other[name], "x", color=color, alpha=0.7)
            ax.set_title(title, fontsize=9)
            ax.set_xlabel("rock height [m]")
            if log:
                ax.set_yscale("symlog", linthresh=1.0 if name == "crest_transport" else 1e-4)
    axes[0].legend(fontsize=7)
    fig.suptitle("Fig. 4 sweeps at 15 s (lines: seed 0, 20 ms windows; crosses: seed 1 and 10 ms windows)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    print(f"wrote {out}")
    for sweep in ("s60", "w110"):
        for model in ("balanced", "paper"):
            for suffix in ("", "-seed1", "-10ms"):
                heights, values = series(root, sweep, model, suffix)
                for k, h in enumerate(heights):
                    cells = " | ".join(f"{values[m][k]:.3g}" for m, *_ in MEASURES)
                    print(f"| {sweep}{suffix} | {h:g} m | {model} | {cells} |")


if __name__ == "__main__":
    main(*sys.argv[1:3])
