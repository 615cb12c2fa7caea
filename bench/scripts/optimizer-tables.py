#!/usr/bin/env python3
"""The optimizers' tables (docs/benchmarks.md, "The evolution and the optimizers") from a directory `bench/scripts/optimizers.sh` filled.

    python3 bench/scripts/optimizer-tables.py DIR

Prints, as Markdown:
- per optimizer, the evaluations each run made and the span from its first commit to its last;
- the best fitness found by the end and after 55 evaluations (the paper's budget), mean and
  standard deviation over the seeds, from each run's store;
- the median over the seeds of `DIR/reevaluate.txt` (each run's best sets raced again on fresh
  seeds), against the known gait on the same seeds.
"""
import datetime
import pathlib
import re
import sqlite3
import statistics
import sys

OPTIMIZERS = ["ga", "cmaes", "policy-gradient", "hill-climber"]
PAPER_BUDGET = 55


def mean_sd(values):
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.1f} ± {sd:.1f}"


def committed(text):
    return datetime.datetime.fromisoformat(text.replace("Z", "+00:00"))


def store_figures(run_dir):
    store = sqlite3.connect(f"file:{run_dir / 'run.sqlite'}?mode=ro", uri=True)
    rows = store.execute(
        "SELECT seq, forward_fitness, backward_fitness, committed_at FROM evaluations ORDER BY seq"
    ).fetchall()
    if not rows:
        sys.exit(f"{run_dir}: no evaluations in its store")
    early = [row for row in rows if row[0] <= PAPER_BUDGET]
    span = (committed(rows[-1][3]) - committed(rows[0][3])).total_seconds()
    return {
        "evaluations": len(rows),
        "span_s": span,
        "end": (max(r[1] for r in rows), max(r[2] for r in rows)),
        "early": (max(r[1] for r in early), max(r[2] for r in early)),
    }


def reevaluated(path):
    """{(optimizer, run, set): {column: value}} from the tables of reevaluate.txt."""
    table = {}
    optimizer = None
    for line in path.read_text().splitlines():
        if line.startswith("== "):
            optimizer = line[3:].strip()
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if optimizer is None or len(cells) != 9 or cells[0] in ("run", "---"):
            continue
        number = lambda cell: float(re.match(r"-?[\d.]+(e-?\d+)?", cell).group(0))
        table[(optimizer, cells[0], cells[1])] = {
            "xdot": number(cells[2]),
            "dy": number(cells[3]),
            "dphi": number(cells[4]),
            "F": number(cells[7]),
            "top": number(cells[8]),
        }
    return table


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    root = pathlib.Path(sys.argv[1])
    runs = {opt: sorted(root.glob(f"{opt}-seed*/run.sqlite")) for opt in OPTIMIZERS}
    if not any(runs.values()):
        sys.exit(f"{root}: no <optimizer>-seedN/run.sqlite here; run bench/scripts/optimizers.sh first")

    print("| optimizer | evaluations per run | first to last commit | best at the end: forward | backward "
          f"| best after {PAPER_BUDGET}: forward | backward |")
    print("|---|---|---|---|---|---|---|")
    for opt, stores in runs.items():
        figures = [store_figures(store.parent) for store in stores]
        if not figures:
            continue
        counts = sorted({f["evaluations"] for f in figures})
        spans = [f["span_s"] for f in figures]
        print(
            f"| {opt} | {', '.join(map(str, counts))} | {min(spans):.0f} to {max(spans):.0f} s "
            f"| {mean_sd([f['end'][0] for f in figures])} | {mean_sd([f['end'][1] for f in figures])} "
            f"| {mean_sd([f['early'][0] for f in figures])} | {mean_sd([f['early'][1] for f in figures])} |"
        )

    path = root / "reevaluate.txt"
    if not path.is_file():
        sys.exit(f"{path}: missing; the script's last step writes it")
    table = reevaluated(path)
    known_forward = [v for (o, r, s), v in table.items() if s == "known, forward part"]
    known_backward = [v for (o, r, s), v in table.items() if s == "known, backward part"]
    if not known_forward or not known_backward:
        sys.exit(f"{path}: no rows of the known gait")
    kf, kb = known_forward[0], known_backward[0]
    print()
    print(f"The known gait on the same seeds: forward xdot {kf['xdot']:.0f} mm/s, dy {kf['dy']:.1f} mm, "
          f"dphi {kf['dphi']:.3f} rad, F {kf['F']:.1f}, straight top speed {kf['top']:.0f} mm/s; "
          f"backward xdot {kb['xdot']:.0f} mm/s, F {kb['F']:.1f}.")
    print()
    print("| optimizer | best forward: course xdot mm/s | dy mm | dphi rad | F | straight top mm/s (each run) "
          "| best backward: course xdot mm/s | F |")
    print("|---|---|---|---|---|---|---|---|")
    for opt in OPTIMIZERS:
        forward = [v for (o, r, s), v in sorted(table.items()) if o == opt and s == "best forward"]
        backward = [v for (o, r, s), v in sorted(table.items()) if o == opt and s == "best backward"]
        if not forward or not backward:
            continue
        med = lambda rows, key: statistics.median(row[key] for row in rows)
        tops = ", ".join("fell" if row["top"] == 0 else f"{row['top']:.0f}" for row in forward)
        print(
            f"| {opt} | {med(forward, 'xdot'):.0f} ({med(forward, 'xdot') / kf['xdot']:.2f} x known) "
            f"| {med(forward, 'dy'):.1f} ({med(forward, 'dy') / kf['dy']:.2f} x) "
            f"| {med(forward, 'dphi'):.3f} ({med(forward, 'dphi') / kf['dphi']:.2f} x) "
            f"| {med(forward, 'F'):.1f} | {med(forward, 'top'):.0f} ({tops}) "
            f"| {med(backward, 'xdot'):.0f} ({med(backward, 'xdot') / kb['xdot']:.2f} x) | {med(backward, 'F'):.1f} |"
        )


if __name__ == "__main__":
    main()
