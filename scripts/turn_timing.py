"""How soon a policy turns the ball, against how soon the turn test needs it.

From dribble-eval's turn-heading.csv (`--protocol turn`, best with `--turn-hold-s 10`): per
turn case, the mean fraction of the commanded turn the ball's heading (and the robot's yaw)
has made at each time after the turn, and the median times at which the ball's heading
first passes 10 % (the onset) and 90 % of the turn. `--model` prints, instead, the paper-style
window's direction error (lines fitted before the turn and from 1 s to 4 s after it, as
`dribble_task::evaluation::turn_result`) of a ball rolling at a constant speed whose heading
starts turning `onset` s after the command and turns at a constant rate for `duration` s:
the timing a policy has to reach for an error bar (≤ 10 %: the whole turn made ~2 s after the
command).

  python3 scripts/turn_timing.py runs/eval/turn-heading.csv
  python3 scripts/turn_timing.py --model [--turn-deg 90] [--speed 0.75]
"""
import argparse
import collections
import csv
import math
import statistics

from turn_phase import TURN_DEG
TIMES = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 8.0)


def fit_direction(points):
    """The principal axis of the points, pointing from the first toward the last (rad)."""
    n = len(points)
    mx, my = sum(p[0] for p in points) / n, sum(p[1] for p in points) / n
    sxx = sum((p[0] - mx) ** 2 for p in points)
    syy = sum((p[1] - my) ** 2 for p in points)
    sxy = sum((p[0] - mx) * (p[1] - my) for p in points)
    th = 0.5 * math.atan2(2 * sxy, sxx - syy)
    along = (points[-1][0] - points[0][0]) * math.cos(th) + (points[-1][1] - points[0][1]) * math.sin(th)
    return th + math.pi if along < 0 else th


def window_error(turn_deg, onset, duration, speed, dt=0.02, settle=1.0, window=4.0):
    """The paper-style window's relative direction error of the modelled ball (straight before
    the command, so the line before it is the x axis)."""
    th = math.radians(turn_deg)
    x = y = t = 0.0
    pts = []
    while t <= window + 1e-9:
        frac = 0.0 if t < onset else (1.0 if duration <= 0 else min(1.0, (t - onset) / duration))
        if t >= settle:
            pts.append((x, y))
        x += speed * math.cos(th * frac) * dt
        y += speed * math.sin(th * frac) * dt
        t += dt
    change = math.degrees(fit_direction(pts))
    return abs(change - turn_deg) / abs(turn_deg)


def model(a):
    durations = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0)
    print(f"Window error (%) of a ball at {a.speed} m/s turned {a.turn_deg}°: rows the onset after the command (s), "
          "columns the turn's duration (s)\n")
    print("| onset \\ duration | " + " | ".join(f"{d:.1f}" for d in durations) + " |")
    print("|---" * (len(durations) + 1) + "|")
    for onset in (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0):
        cells = " | ".join(f"{100 * window_error(a.turn_deg, onset, d, a.speed):.0f}" for d in durations)
        print(f"| {onset:.2f} | {cells} |")


def first_time(rows, frac):
    """The first time since the turn at which the fraction reaches `frac` (None if never)."""
    return next((t for t, f in rows if t > 0 and f >= frac), None)


def measured(a):
    series = collections.defaultdict(list)
    with open(a.csv) as f:
        for r in csv.DictReader(f):
            turn = TURN_DEG.get(r["turn"])
            if turn is None:
                raise SystemExit(f"{a.csv}: turn {r['turn']!r} is not one of {sorted(TURN_DEG)}")
            robot = float(r["robot_heading_change_deg"]) if r.get("robot_heading_change_deg") else float("nan")
            series[(r["rollout"], r["turn"])].append((float(r["t_since_turn_s"]), float(r["heading_change_deg"]) / turn, robot / turn))
    print("| case | roll-outs | " + " | ".join(f"{t:g} s" for t in TIMES) + " | onset (10 %) | 90 % |")
    print("|---" * (len(TIMES) + 4) + "|")
    for case in TURN_DEG:
        runs = [sorted(v) for (ro, c), v in series.items() if c == case]
        if not runs:
            continue
        cells = []
        for t in TIMES:
            near = [min(rs, key=lambda p: abs(p[0] - t)) for rs in runs]
            near = [p for p in near if abs(p[0] - t) < 0.05]
            if near:
                cells.append(f"{statistics.mean(p[1] for p in near):.2f} ({statistics.mean(p[2] for p in near):.2f})")
            else:
                cells.append("–")

        def median_time(frac):
            ts = [first_time([(p[0], p[1]) for p in rs], frac) for rs in runs]
            got = [t for t in ts if t is not None]
            # Roll-outs that never get there count as later than any that do.
            if len(got) * 2 <= len(ts):
                return "never (most)"
            return f"{statistics.median(got + [math.inf] * (len(ts) - len(got))):.1f} s"

        print(f"| {case} | {len(runs)} | " + " | ".join(cells) + f" | {median_time(0.1)} | {median_time(0.9)} |")
    print("\nCells: the ball's heading change as a fraction of the commanded turn (the robot's yaw in brackets), "
          "mean over the roll-outs; onset and 90 %: the median first time the ball's fraction passes it.")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", nargs="?", help="a turn-heading.csv from dribble-eval --protocol turn")
    ap.add_argument("--model", action="store_true", help="print the modelled window error instead")
    ap.add_argument("--turn-deg", type=float, default=90.0, help="--model: the commanded turn, degrees")
    ap.add_argument("--speed", type=float, default=0.75, help="--model: the ball's speed, m/s")
    a = ap.parse_args()
    if a.model:
        if a.turn_deg == 0 or a.speed <= 0:
            raise SystemExit(f"--turn-deg {a.turn_deg} / --speed {a.speed}: need a nonzero turn and a positive speed")
        model(a)
    elif a.csv:
        measured(a)
    else:
        ap.error("give a turn-heading.csv or --model")


if __name__ == "__main__":
    main()
