#!/usr/bin/env python3
"""Whether two run stores hold the same run: the final populations, the random generator's
position, every evaluation's outcome and job (the wall time aside), every individual and every
generation's summary. Prints one line per part; exits 1 if any differs.

    bench/scripts/same-run.py runs/a/run.sqlite runs/b/run.sqlite
"""
import sqlite3, json, sys
def load(path):
    db = sqlite3.connect(path)
    state = json.loads(db.execute("select value from meta where key='state'").fetchone()[0])
    ev = {}
    for job_id, outcome, job in db.execute("select job_id, outcome, job from evaluations"):
        o = json.loads(outcome); o['wall_s'] = 0
        ev[job_id] = (o, job)
    ind = db.execute("select population,id,generation,genes,origin from individuals order by population,id").fetchall()
    gen = db.execute("select population,generation,best_id,best_fitness,mean_fitness,ranked,completed_at_seq from generations order by population,generation").fetchall()
    return state['populations'], state['rng'], ev, ind, gen
a, b = load(sys.argv[1]), load(sys.argv[2])
names = ['populations', 'rng', 'evaluations', 'individuals', 'generations']
for n, x, y in zip(names, a, b):
    print(n, 'identical' if x == y else 'DIFFERENT', len(x))
sys.exit(0 if a == b else 1)
