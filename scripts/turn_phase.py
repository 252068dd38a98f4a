"""The turn test by gait phase: from dribble-eval's turn.csv of a run with
`--turn-start-wait-s` (each roll-out first waits a random time at zero command, so that it
reaches the ball and the turn at another point of the gait cycle), the roll-outs binned by
their wait modulo the gait period: per bin how many took the ball into the turn circle, and
the mean fraction of the commanded turn made in the paper-style window (1.0: all of it; the
sign is the commanded way's). A policy whose outcome depends on the phase it starts at shows
it here; a fixed start (`--turn-start-wait-s 0`, the default) samples one phase only.

  python3 scripts/turn_phase.py [--period 0.8] [--bins 8] runs/eval/turn.csv [more.csv ...]
"""
import argparse
import csv

TURN_DEG = {"left 45°": 45.0, "left 90°": 90.0, "right 45°": -45.0, "right 90°": -90.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--period", type=float, default=0.8, help="gait period, s (env.dribble.gait_period_s)")
    ap.add_argument("--bins", type=int, default=8, help="bins per gait period")
    ap.add_argument("csv", nargs="+", help="turn.csv files of dribble-eval --protocol turn")
    a = ap.parse_args()
    for path in a.csv:
        rows = list(csv.DictReader(open(path)))
        if not rows or "start_wait_s" not in rows[0]:
            raise SystemExit(f"{path}: no start_wait_s column (a turn.csv of dribble-eval from 2026-12-24 on)")
        bins = [[0, 0, []] for _ in range(a.bins)]
        for r in rows:
            phase = (float(r["start_wait_s"]) % a.period) / a.period
            b = bins[min(int(phase * a.bins), a.bins - 1)]
            b[0] += 1
            if r["completed"] == "1":
                b[1] += 1
                b[2].append(float(r["change_deg"]) / TURN_DEG[r["turn"]])
        print(f"{path}: {len(rows)} roll-outs")
        print("| start phase (of the cycle) | into the circle | mean fraction of the turn in the window |")
        print("|---|---|---|")
        for k, (n, done, frac) in enumerate(bins):
            mean = f"{sum(frac) / len(frac):.2f}" if frac else "–"
            print(f"| {k / a.bins:.3f}–{(k + 1) / a.bins:.3f} | {done} of {n} | {mean} |")


if __name__ == "__main__":
    main()
