#!/usr/bin/python3
"""Writes orbit-swings.jsonl: the eye 2.4 from the centre at 15 deg elevation,
looking at the centre (fov 40), holds 2 s, then swings 70 deg of yaw around the
object within 250 ms (smoothstep), and again, alternating direction: 6 holds,
13.25 s. Each swing needs rays (pencils) the hold before did not: the
"recorded head motion" of eval-session (docs/session-quality.md). Keys every
10 ms within swings, at the ends of holds.

  tools/eval/traces/orbit-swings.py > tools/eval/traces/orbit-swings.jsonl
"""
import json
import math

DIST, PITCH, FOV = 2.4, math.radians(15), 40.0
HOLD_MS, SWING_MS, SWING_DEG, HOLDS = 2000.0, 250.0, 70.0, 6


def pose(t, yaw_deg):
    y = math.radians(yaw_deg)
    eye = [DIST * math.cos(PITCH) * math.sin(y), DIST * math.sin(PITCH), DIST * math.cos(PITCH) * math.cos(y)]
    return {"t_ms": round(t, 3), "eye": [round(v, 9) for v in eye], "target": [0.0, 0.0, 0.0],
            "up": [0.0, 1.0, 0.0], "fov_deg": FOV}


def main():
    t, yaw, lines = 0.0, 30.0, []
    for i in range(HOLDS):
        lines.append(pose(t, yaw))
        t += HOLD_MS
        lines.append(pose(t, yaw))
        if i == HOLDS - 1:
            break
        step = SWING_DEG if i % 2 == 0 else -SWING_DEG
        for k in range(1, int(SWING_MS / 10) + 1):
            s = k * 10 / SWING_MS
            lines.append(pose(t + k * 10, yaw + step * s * s * (3 - 2 * s)))
        t += SWING_MS
        yaw += step
    out = []
    for p in lines:
        if out and p["t_ms"] <= out[-1]["t_ms"]:
            continue
        out.append(p)
    for p in out:
        print(json.dumps(p))


if __name__ == "__main__":
    main()
