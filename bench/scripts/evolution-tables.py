#!/usr/bin/env python3
"""The tables of the five seeds' runs (docs/benchmarks.md, "The evolution and the optimizers"), from finished runs.

Usage: bench/scripts/evolution-tables.py runs/seed-1 runs/seed-2 ...

Reads each RUN_DIR/run.sqlite (tables `individuals`, `evaluations`, `generations`) and prints,
as Markdown, the best and mean fitness per generation for each population: figure 4's figures,
as the evolution saw them.

The terms of the best individuals are not here: the best is the largest of many noisy
evaluations, so the evaluation that selected it overstates it. `gaitfarm bench reevaluate
RUN_DIR...` races the known gait and each run's best sets again on fresh seeds.
"""

import sqlite3
import sys
from pathlib import Path

PARTS = ["forward", "backward"]


def open_run(run_dir):
    path = Path(run_dir) / "run.sqlite"
    if not path.is_file():
        sys.exit(f"{path}: no run store (give the --run-dir of a finished `gaitfarm farm`)")
    return sqlite3.connect(f"file:{path}?mode=ro", uri=True)


def generations(db, population):
    rows = db.execute(
        "SELECT generation, best_id, best_fitness, mean_fitness FROM generations"
        " WHERE population = ? ORDER BY generation",
        (population,),
    ).fetchall()
    return {g: (best_id, best, mean) for g, best_id, best, mean in rows}


def main(run_dirs):
    if not run_dirs:
        sys.exit(__doc__)
    runs = [(Path(d).name, open_run(d)) for d in run_dirs]
    names = " | ".join(name for name, _ in runs)
    for part in PARTS:
        print(f"{part} population, best / mean fitness per generation:\n")
        print(f"| generation | {names} |")
        print("|---" * (len(runs) + 1) + "|")
        tables = [generations(db, part) for _, db in runs]
        last = max((max(t) for t in tables if t), default=-1)
        for g in range(last + 1):
            cells = [f"{t[g][1]:.1f} / {t[g][2]:.1f}" if g in t else "" for t in tables]
            print(f"| {g} | " + " | ".join(cells) + " |")
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
