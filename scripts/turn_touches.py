"""Touches in the turn test: from dribble-eval's turn-heading.csv (the ball's heading since the
turn, per roll-out), a touch is a step of more than 4° in the ball's heading within 0.2 s (the
ball rolls straight between touches). Prints, per file, when the first touch after the turn
comes, how often the ball is touched, how far each touch turns it toward the command, and the
ball's heading change from 1 s before the turn to 0.3 s after it — a touch the policy made
before it could know the turn, the same in every case, which the test's line fit counts as
part of the turn. Where the CSV has the robot–ball distance (`ball_distance_m`), also its mean
over the half second before the turn and over the paper's window (1 to 4 s after it).

  python3 scripts/turn_touches.py runs/eval/turn-heading.csv [more.csv ...]
"""
import collections
import csv
import math
import sys


def touches(samples):
    """(t, change of heading) per touch in samples [(t, heading_deg)] from the turn on."""
    out, i = [], 0
    while i < len(samples):
        j = i
        while j < len(samples) and samples[j][0] - samples[i][0] < 0.2:
            j += 1
        if j < len(samples) and abs(samples[j][1] - samples[i][1]) > 4.0:
            k = j
            while k + 1 < len(samples) and abs(samples[k + 1][1] - samples[k][1]) > 0.3:
                k += 1
            out.append((samples[i][0], samples[k][1] - samples[i][1]))
            i = k + 1
        else:
            i += 1
    return out


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    mean = lambda x: sum(x) / len(x) if x else float("nan")
    for path in sys.argv[1:]:
        by = collections.defaultdict(list)
        around = collections.defaultdict(dict)
        at_turn, in_window = [], []
        for r in csv.DictReader(open(path)):
            t, h = float(r["t_since_turn_s"]), float(r["heading_change_deg"])
            d = float(r.get("ball_distance_m") or "nan")
            if not math.isnan(d) and -0.5 <= t <= 0.0:
                at_turn.append(d)
            if not math.isnan(d) and 1.0 <= t <= 4.0:
                in_window.append(d)
            if t >= 0.0:
                by[(r["rollout"], r["turn"])].append((t, h))
            for at in (-1.0, 0.3):
                if abs(t - at) < 0.011:
                    around[r["rollout"]][at] = h
        before = [a[0.3] - a[-1.0] for a in around.values() if len(a) == 2]
        first, gaps, toward, rates = [], [], [], []
        for (_, turn), v in by.items():
            sign = 1.0 if turn.startswith("left") else -1.0
            ev = touches(v)
            if ev:
                first.append(ev[0][0])
            gaps += [b[0] - a[0] for a, b in zip(ev, ev[1:])]
            toward += [sign * d for _, d in ev]
            if v and v[-1][0] > 0:
                rates.append(len(ev) / v[-1][0])
        right_way = sum(d > 0 for d in toward)
        print(f"{path}: first touch after the turn {mean(first):.2f} s; {mean(rates):.2f} touches/s (one per {mean(gaps):.2f} s); "
              f"per touch {mean(toward):+.1f}° toward the command; {right_way} of {len(toward)} touches the commanded way; "
              f"before the turn (−1 s to +0.3 s) {mean(before):+.1f}° left"
              + (f"; ball {mean(at_turn):.2f} m from the base at the turn, {mean(in_window):.2f} m in the window" if at_turn else ""))


if __name__ == "__main__":
    main()
