"""Synthetic MOT gt/hypothesis pair and py-motmetrics 1.4.0's scores of it (golden for tests/tracking.rs).

Run with numpy, scipy, pandas and motmetrics==1.4.0 installed:  python make_goldens.py
Writes gt.txt, hyp.txt (MOT15 text) and expected.json. Nothing here comes from real footage.
"""
import json
import random

import numpy as np

np.asfarray = getattr(np, "asfarray", lambda a, dtype=float: np.asarray(a, dtype=dtype))  # numpy 2
import motmetrics as mm

random.seed(11)
FRAMES, OBJECTS = 60, 6
gt, hyp = [], []
for o in range(1, OBJECTS + 1):
    x, y = random.uniform(0, 500), random.uniform(0, 400)
    vx, vy = random.uniform(-4, 4), random.uniform(-4, 4)
    w, h = random.uniform(15, 40), random.uniform(30, 80)
    start, end = random.randint(1, 20), random.randint(40, FRAMES)
    hid = 100 + o
    for f in range(start, end + 1):
        x, y = x + vx, y + vy
        gt.append((f, o, round(x, 2), round(y, 2), round(w, 2), round(h, 2)))
        if random.random() < 0.1:
            continue  # miss
        if random.random() < 0.04:
            hid += 10  # identity change
        j = 3.0
        hyp.append((f, hid, round(x + random.gauss(0, j), 2), round(y + random.gauss(0, j), 2),
                    round(w * max(0.2, 1 + random.gauss(0, 0.1)), 2), round(h, 2)))
for f in range(1, FRAMES + 1):
    if random.random() < 0.3:
        hyp.append((f, 900 + f // 15, round(random.uniform(0, 500), 2), round(random.uniform(0, 400), 2), 30.0, 60.0))
gt.sort()
hyp.sort()
for name, rows in (("gt.txt", gt), ("hyp.txt", hyp)):
    with open(name, "w") as fh:
        for r in rows:
            fh.write("%d,%d,%s,%s,%s,%s,1,-1,-1,-1\n" % tuple(r))

acc = mm.utils.compare_to_groundtruth(mm.io.loadtxt("gt.txt", fmt="mot15-2D"),
                                      mm.io.loadtxt("hyp.txt", fmt="mot15-2D"), "iou", distth=0.5)
names = ["mota", "motp", "idf1", "idp", "idr", "num_switches", "num_false_positives", "num_misses",
         "num_matches", "num_fragmentations", "mostly_tracked", "partially_tracked", "mostly_lost"]
s = mm.metrics.create().compute(acc, metrics=names, name="x").to_dict("records")[0]
with open("expected.json", "w") as fh:
    json.dump({k: (float(v) if isinstance(v, float) else int(v)) for k, v in s.items()}, fh, indent=1)
    fh.write("\n")
