"""One line per turn test: from dribble-eval's turn.csv (one per evaluation directory), the mean
direction error over the four cases in the paper-style window and in the long one (the error
of each case's mean change, as dribble-eval's tables give it), ⟲ where a case's mean change
has the wrong sign, the roll-outs that took the ball into the turn circle, falls, and the mean
ball speed. `scripts/judge_turns.sh` runs the evaluations and calls this.

  python3 scripts/turn_summary.py runs/judge/it-00000400 [more evaluation directories ...]
"""
import csv
import math
import os
import sys


def summary(path):
    """The summary line of the turn.csv in directory `path`."""
    rows = list(csv.DictReader(open(os.path.join(path, "turn.csv"))))
    cases = {}
    for r in rows:
        cases.setdefault(r["turn"], []).append(r)
    parts, done, falls, speeds = [], 0, 0, []
    for key in ("change_deg", "long_change_deg"):
        errs, wrong = [], False
        for name, rs in cases.items():
            sign = 1.0 if name.startswith("left") else -1.0
            want = sign * float(name.split()[1].rstrip("°"))
            got = [float(r[key]) for r in rs if r["completed"] == "1" and r[key] not in ("", "nan", "NaN")]
            if not got:
                errs.append(float("nan"))
                continue
            mean = sum(got) / len(got)
            errs.append(abs(mean - want) / abs(want))
            wrong |= mean * sign <= 0.0
        if not errs or any(math.isnan(e) for e in errs):
            parts.append("– (a case never reached the circle)")
        else:
            parts.append(f"{100 * sum(errs) / len(errs):.0f} %{' ⟲' if wrong else ''}")
    for r in rows:
        done += r["completed"] == "1"
        falls += r["fell"] == "1"
        if r["completed"] == "1":
            speeds.append(float(r["mean_speed_m_s"]))
    speed = f"{sum(speeds) / len(speeds):.2f} m/s" if speeds else "–"
    return f"{os.path.basename(os.path.normpath(path))}: window {parts[0]} / long {parts[1]} ({done} of {len(rows)} completed, {falls} falls, ball {speed})"


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        sys.exit(0 if len(sys.argv) > 1 else 2)
    for d in sys.argv[1:]:
        print(summary(d))
