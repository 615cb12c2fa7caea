#!/usr/bin/env python3
"""The tables of docs/benchmarks.md's "The evolution over five seeds", from finished runs.

Usage: scripts/evolution-tables.py runs/seed-1 runs/seed-2 ...

Reads each RUN_DIR/run.sqlite (tables `individuals`, `evaluations`, `generations`) and prints,
as Markdown: best and mean fitness per generation for each population; the terms of the known
gait, of generation 0's best and of the last generation's best; and the last best forward
individual's terms as multiples of the known gait's.
"""

import json
import sqlite3
import sys
from pathlib import Path

TERMS = ["xdot_mm_s", "dy_mm", "dphi_rad", "zddot_mm2_s4", "p_blind"]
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


def terms_of(db, part, individual):
    """The terms of `individual`'s part in its evaluation: a survivor keeps the fitness of the
    run it was evaluated in, which may be generations before it is best."""
    column = "forward_id" if part == "forward" else "backward_id"
    query = f"SELECT outcome FROM evaluations WHERE {column} = ? ORDER BY seq LIMIT 1"
    row = db.execute(query, (individual,)).fetchone()
    if row is None:
        return None
    return json.loads(row[0]).get(part)


def known_individual(db, part):
    for individual, origin in db.execute(
        "SELECT id, origin FROM individuals WHERE population = ? AND generation = 0", (part,)
    ):
        if "known" in origin.lower():
            return individual
    return None


def fmt_terms(terms):
    if terms is None:
        return "(none)"
    return "{:.0f} / {:.0f} / {:.3f} / {:.2e} / {:.3f}".format(*(terms[t] for t in TERMS))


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
    print("The known gait against the best individual of generation 0 and of the end (the best's own")
    print("evaluation; xdot mm/s, dy mm, dphi rad, zddot (mm/s^2)^2, p_blind):\n")
    print("| run | part | known gait | best of generation 0 | best at the end |")
    print("|---|---|---|---|---|")
    ratios = []
    for name, db in runs:
        for part in PARTS:
            table = generations(db, part)
            if not table:
                continue
            end = max(table)
            known = known_individual(db, part)
            known_terms = terms_of(db, part, known) if known is not None else None
            first = terms_of(db, part, table[0][0])
            final = terms_of(db, part, table[end][0])
            print(f"| {name} | {part} | {fmt_terms(known_terms)} | {fmt_terms(first)} | {fmt_terms(final)} (generation {end}) |")
            if part == "forward" and known_terms and final:
                ratios.append((name, *(final[t] / known_terms[t] for t in TERMS[:3])))
    print("\nThe best forward individual at the end against the known gait on the same course:\n")
    print("| run | xdot, times the known gait's | dy, times | dphi, times |")
    print("|---|---|---|---|")
    for name, xdot, dy, dphi in ratios:
        print(f"| {name} | {xdot:.3f} | {dy:.2f} | {dphi:.2f} |")
    if ratios:
        xdots = sorted(r[1] for r in ratios)
        print(f"\nmedian xdot ratio: {xdots[len(xdots) // 2]:.3f}")


if __name__ == "__main__":
    main(sys.argv[1:])
