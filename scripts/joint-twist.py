#!/usr/bin/env python3
"""Twist of BVH joints about their own bone, per file: median and 90th percentile, degrees.

For each joint J with child C, the twist is the rotation of J's local rotation about the unit
vector of C's OFFSET (swing-twist decomposition), over the motion frames (file frames 10 on:
cmu-daz frame 0 is a T-pose, 1-9 blend into the capture). Standard library only.

Usage: scripts/joint-twist.py FILE.bvh... [--joints lShldr:lForeArm,lForeArm:lHand,...]
"""
import math
import sys

AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
DEFAULT_PAIRS = "lShldr:lForeArm,rShldr:rForeArm,lForeArm:lHand,rForeArm:rHand"


def multiply(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def axis_angle(axis, degrees):
    half = math.radians(degrees) / 2.0
    s = math.sin(half)
    return (math.cos(half), s * axis[0], s * axis[1], s * axis[2])


def read_bvh(path):
    lines = open(path, encoding="latin-1").read().replace("\r", "").split("\n")
    stack, current, column, channels, offsets = [], None, 0, {}, {}
    for line in lines:
        tokens = line.split()
        if not tokens:
            continue
        if tokens[0] in ("ROOT", "JOINT"):
            current = tokens[1]
        elif tokens[0] == "End":
            current = None
        elif tokens[0] == "{":
            stack.append(current)
        elif tokens[0] == "}":
            stack.pop()
            current = stack[-1] if stack else None
        elif tokens[0] == "OFFSET" and current is not None:
            offsets.setdefault(current, tuple(map(float, tokens[1:4])))
        elif tokens[0] == "CHANNELS":
            channels[current] = (column, tokens[2:])
            column += int(tokens[1])
        elif tokens[0] == "MOTION":
            break
    start = next(i for i, l in enumerate(lines) if l.strip().startswith("Frame Time")) + 1
    frames = [list(map(float, l.split())) for l in lines[start:] if l.strip()]
    return channels, offsets, frames[10:]


def local_rotation(channels, joint, frame):
    column, names = channels[joint]
    q = (1.0, 0.0, 0.0, 0.0)
    for i, name in enumerate(names):
        if name.endswith("rotation"):
            q = multiply(q, axis_angle(AXES[name[0]], frame[column + i]))  # first listed outermost
    return q


def twist_degrees(q, axis):
    along = q[1] * axis[0] + q[2] * axis[1] + q[3] * axis[2]
    norm = math.hypot(q[0], along)
    return math.degrees(2.0 * math.acos(min(1.0, abs(q[0]) / norm))) if norm > 0 else 0.0


def main(argv):
    pairs = DEFAULT_PAIRS
    files = []
    for arg in argv:
        if arg.startswith("--joints="):
            pairs = arg.split("=", 1)[1]
        else:
            files.append(arg)
    if not files:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    for path in files:
        channels, offsets, frames = read_bvh(path)
        cells = []
        for pair in pairs.split(","):
            joint, child = pair.split(":")
            if joint not in channels or child not in offsets or not frames:
                cells.append(f"{joint} -")
                continue
            a = offsets[child]
            n = math.sqrt(sum(c * c for c in a))
            axis = tuple(c / n for c in a)
            twists = sorted(twist_degrees(local_rotation(channels, joint, f), axis) for f in frames)
            cells.append(f"{joint} {twists[len(twists) // 2]:.0f}/{twists[len(twists) * 9 // 10]:.0f}")
        print(path, " ".join(cells))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
