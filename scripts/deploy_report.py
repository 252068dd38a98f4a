"""Summarises deploy_sim.sh runs as markdown table rows: how the policy did on the robot side
(truth from robot/robot.csv) and how the loop ran (deploy/summary.toml, deploy/cycles.csv).

  .venv/bin/python scripts/deploy_report.py runs/deploy-sim2sim/*/
"""
import csv
import math
import pathlib
import sys
import tomllib

FALL_HEIGHT = 0.45  # sim-worker's fall height (t1_stand.rs, dribble fall_height)
REACH = 0.5  # env.dribble.reach_distance


def row(d):
    d = pathlib.Path(d)
    robot = list(csv.DictReader(open(d / "robot/robot.csv")))
    summ = tomllib.loads((d / "deploy/summary.toml").read_text().replace("nan", '"nan"'))
    meta = tomllib.loads((d / "case.toml").read_text()) if (d / "case.toml").exists() else {}
    pol = [r for r in robot if r["mode"] == "2"]
    if not pol:
        return f"| {meta.get('side', '?')} | {meta.get('policy', d.name)} | {meta.get('ball', '')} | 0 s | – | – | – | – | – |"
    t0 = float(pol[0]["t_s"])
    z = [float(r["base_z"]) for r in pol]
    fell_at = next((float(r["t_s"]) - t0 for r in pol if float(r["base_z"]) < FALL_HEIGHT), None)
    dist = [math.hypot(float(r["ball_x"]) - float(r["base_x"]), float(r["ball_y"]) - float(r["base_y"])) for r in pol]
    reach = next((float(r["t_s"]) - t0 for r, dd in zip(pol, dist) if dd < REACH), None)
    cycles = list(csv.DictReader(open(d / "deploy/cycles.csv")))
    view = [int(c["ball_in_view"]) for c in cycles if c["mode"] == "policy"]
    has_ball = meta.get("ball", "") != ""
    fmt = lambda v, unit="": "–" if v is None else f"{v:.1f}{unit}"
    lat = summ["state_to_targets_us"]
    return (
        f"| {meta.get('side', '?')} | {meta.get('policy', d.name)} | {meta.get('ball', '–') or '–'} | {float(pol[-1]['t_s']) - t0:.1f} s | "
        f"{'fell at ' + fmt(fell_at, ' s') if fell_at is not None else 'no'} | {min(z):.2f} m | "
        + (f"{dist[0]:.1f} → {min(dist):.2f} m | {fmt(reach, ' s')} | {100 * sum(view) / max(len(view), 1):.0f} % |" if has_ball else "– | – | – |")
        + f" {lat[0]:.0f} / {lat[1]:.0f} µs |"
    )


HEADER = ("| robot side | policy | ball start (m) | policy time | fell | lowest base | ball distance start → closest | reached (< 0.5 m) | ball in view | state→targets p50 / p99 |\n"
          "|---|---|---|---|---|---|---|---|---|---|")

if __name__ == "__main__":
    print(HEADER)
    for d in sys.argv[1:]:
        print(row(d))
