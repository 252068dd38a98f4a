"""One line per turn test: from dribble-eval's turn.csv (one per evaluation directory), the mean
direction error over the four cases in the paper-style window and in the long one (the error
of each case's mean change, as dribble-eval's tables give it), ⟲ where a case's mean change
has the wrong sign, the roll-outs that took the ball into the turn circle, falls, and the mean
ball speed. `scripts/judge_turns.sh` runs the evaluations and calls this.

With `--csv FILE --run RUN` it also writes the numbers as a metrics table, one row per
evaluation directory (named `it-<iteration>-…`, as judge_turns.sh names them), with the run's
env steps at that iteration (from RUN/metrics.csv, interpolated between its logged rows), so
`broker plot` draws the judged turn error against env steps beside a run's learning curves:
columns `iteration, env_steps, judge/window_error_pct, judge/long_window_error_pct,
judge/wrong_way_cases, judge/into_circle_pct, judge/falls, judge/ball_speed_m_s`.

  python3 scripts/turn_summary.py runs/judge/it-00000400 [more evaluation directories ...]
  python3 scripts/turn_summary.py --csv runs/judge/curves/metrics.csv --run runs/r17 runs/judge/it-*
"""
import csv
import math
import os
import re
import sys

COLUMNS = ("iteration", "env_steps", "judge/window_error_pct", "judge/long_window_error_pct",
           "judge/wrong_way_cases", "judge/into_circle_pct", "judge/falls", "judge/ball_speed_m_s")


def numbers(path):
    """The turn test in directory `path` in numbers: mean errors (%, NaN where a case never
    reached the circle), cases turned the wrong way, roll-outs, completed, falls, ball speed."""
    rows = list(csv.DictReader(open(os.path.join(path, "turn.csv"))))
    cases = {}
    for r in rows:
        cases.setdefault(r["turn"], []).append(r)
    out = {}
    for key in ("change_deg", "long_change_deg"):
        errs, wrong = [], 0
        for name, rs in cases.items():
            sign = 1.0 if name.startswith("left") else -1.0
            want = sign * float(name.split()[1].rstrip("°"))
            got = [float(r[key]) for r in rs if r["completed"] == "1" and r[key] not in ("", "nan", "NaN")]
            if not got:
                errs.append(float("nan"))
                continue
            mean = sum(got) / len(got)
            errs.append(abs(mean - want) / abs(want))
            wrong += mean * sign <= 0.0
        error = 100 * sum(errs) / len(errs) if errs and not any(math.isnan(e) for e in errs) else float("nan")
        out[key] = (error, wrong)
    completed = [r for r in rows if r["completed"] == "1"]
    speeds = [float(r["mean_speed_m_s"]) for r in completed]
    return {
        "window": out["change_deg"], "long": out["long_change_deg"], "rollouts": len(rows),
        "completed": len(completed), "falls": sum(r["fell"] == "1" for r in rows),
        "speed": sum(speeds) / len(speeds) if speeds else float("nan"),
    }


def summary(path, n):
    """The summary line of the turn test in directory `path`, whose `numbers` are `n`."""
    parts = []
    for error, wrong in (n["window"], n["long"]):
        parts.append("– (a case never reached the circle)" if math.isnan(error) else f"{error:.0f} %{' ⟲' if wrong else ''}")
    speed = "–" if math.isnan(n["speed"]) else f"{n['speed']:.2f} m/s"
    return (f"{os.path.basename(os.path.normpath(path))}: window {parts[0]} / long {parts[1]} "
            f"({n['completed']} of {n['rollouts']} completed, {n['falls']} falls, ball {speed})")


def logged_steps(run):
    """(iteration, env steps) of each row of the run's metrics.csv."""
    return [(float(r["iteration"]), float(r["env_steps"])) for r in csv.DictReader(open(os.path.join(run, "metrics.csv")))]


def env_steps_at(rows, iteration):
    """The env steps at `iteration`, interpolated between metrics.csv's logged rows (`rows`,
    `logged_steps`; the learner logs every few iterations, so past the last row by at most one
    logging interval it goes on at the last interval's rate; NaN further out)."""
    for (i0, s0), (i1, s1) in zip(rows, rows[1:]):
        if i0 <= iteration <= i1:
            return s0 if i1 == i0 else s0 + (s1 - s0) * (iteration - i0) / (i1 - i0)
    if len(rows) >= 2:
        (i0, s0), (i1, s1) = rows[-2], rows[-1]
        if i1 < iteration <= i1 + (i1 - i0):
            return s1 + (s1 - s0) * (iteration - i1) / (i1 - i0)
    return rows[-1][1] if rows and rows[-1][0] == iteration else float("nan")


def cell(v):
    """A number as metrics.csv writes it: whole numbers without a fraction, NaN as `NaN`."""
    if math.isnan(v):
        return "NaN"
    return str(int(v)) if float(v).is_integer() else f"{v:.4f}".rstrip("0")


def write_csv(out, run, judged):
    """The metrics table of the evaluation directories (`judged`: (directory, its `numbers`)),
    in iteration order."""
    logged = logged_steps(run)
    table = []
    for d, n in judged:
        m = re.match(r"it-(\d+)", os.path.basename(os.path.normpath(d)))
        if not m:
            sys.exit(f"turn_summary.py: {d}: not an evaluation directory named it-<iteration>-… (judge_turns.sh's)")
        it = int(m.group(1))
        table.append((it, env_steps_at(logged, it), n["window"][0], n["long"][0], n["window"][1],
                      100 * n["completed"] / n["rollouts"] if n["rollouts"] else float("nan"), n["falls"], n["speed"]))
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with open(out, "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for row in sorted(table):
            f.write(",".join(cell(v) for v in row) + "\n")


if __name__ == "__main__":
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip())
        sys.exit(0 if args else 2)
    csv_out = run = None
    while args and args[0] in ("--csv", "--run"):
        if len(args) < 2:
            sys.exit(f"turn_summary.py: {args[0]} needs a value")
        if args[0] == "--csv":
            csv_out = args[1]
        else:
            run = args[1]
        args = args[2:]
    if (csv_out is None) != (run is None):
        sys.exit("turn_summary.py: --csv and --run go together (the run's metrics.csv gives the env steps)")
    if run is not None and not os.path.isfile(os.path.join(run, "metrics.csv")):
        sys.exit(f"turn_summary.py: --run {run}: no metrics.csv there (a run directory)")
    judged = [(d, numbers(d)) for d in args]
    for d, n in judged:
        print(summary(d, n))
    if csv_out is not None:
        write_csv(csv_out, run, judged)
