"""`rig runs` on a large database: 50 runs of 13,000 points each (a 2.5° × 1° hemisphere), every
point with 10 samples, as a lab's store grows to after a year. Issue 29's limit: under 1 s.

Builds the database once (in --db, default a temporary folder; about 2 min and 300 MB), then times
`rig.api.runs` (what `rig runs --json` prints) and the full `rig runs` in a fresh process, three
times each, and prints the best time and its ratio to the 1 s limit.

Run: python benchmarks/runs_listing.py [--db PATH] [--runs 50]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LIMIT_S = 1.0


def build(db: Path, n_runs: int) -> None:
    """n_runs complete runs of the 2.5 × 1 hemisphere plan, each point read 10 times."""
    from goniorig.config import from_dict
    from goniorig.scanning import plan as rp
    from goniorig.scanning.runner import new_run
    from goniorig.store import PointRecord, Sample, Store

    cfg = from_dict({"scan": {"grid": "2.5x1", "reference_every": 0, "stabilisation": {"enabled": False}}})
    plan = rp.build(cfg)
    with Store(db) as st:
        for k in range(n_runs):
            run_id = new_run(st, cfg, {"path": None}, plan)
            batch = []
            for p in plan.points:
                samples = [Sample(100.0 + j, True, (), p.index * 2.0 + j * 0.1) for j in range(10)]
                batch.append(
                    PointRecord(
                        p.index,
                        p.kind,
                        p.c,
                        p.gamma,
                        p.c,
                        p.gamma,
                        p.index * 2.0,
                        p.index * 2.0 + 1.0,
                        104.5,
                        3.0,
                        10,
                        samples,
                        session=1,
                    )
                )
                if len(batch) == 1000:
                    st.record_points(run_id, batch)
                    batch = []
            if batch:
                st.record_points(run_id, batch)
            st.set_status(run_id, "complete")
            print(f"  built run {k + 1}/{n_runs}: {len(plan.points)} points", end="\r", flush=True)
    print()


def best_of(n: int, f) -> float:
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--db", type=Path, default=None)
    ap.add_argument("--runs", type=int, default=50)
    args = ap.parse_args()
    tmp = None
    if args.db is None:
        tmp = tempfile.TemporaryDirectory()
        args.db = Path(tmp.name) / "runs.sqlite"
    if not args.db.exists():
        t = time.perf_counter()
        build(args.db, args.runs)
        print(f"built {args.db} in {time.perf_counter() - t:.0f} s: {args.db.stat().st_size / 1e6:.0f} MB")
    from goniorig import api

    rows = api.runs(str(args.db))
    points = sum(r["points_done"] for r in rows)
    t_api = best_of(3, lambda: api.runs(str(args.db)))
    cmd = [sys.executable, "-m", "goniorig", "runs", "--db", str(args.db)]
    t_cli = best_of(3, lambda: subprocess.run(cmd, check=True, capture_output=True))
    print(f"{len(rows)} runs, {points} points, {args.db.stat().st_size / 1e6:.0f} MB")
    print(f"rig.api.runs: {t_api:.3f} s; limit {LIMIT_S:.0f} s: {t_api / LIMIT_S:.2f}× of the limit")
    print(f"`rig runs` in a new process (start-up included): {t_cli:.3f} s: {t_cli / LIMIT_S:.2f}× of the limit")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
