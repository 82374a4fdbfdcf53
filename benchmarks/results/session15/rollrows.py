"""Rows of the runtime-rollout table from go2_rollouts.sh outputs: the heading-frame speed along each command
(vx for vx, vy for vy, wz for wz; drift = planar speed at the zero command) and whether anything fell.
    python rollrows.py LABEL=PREFIX ...   (reads PREFIX{menagerie,builtin,builtin_d2}.txt; markdown on stdout)"""

import re
import sys

PAT = re.compile(
    r"cmd \(([-\d.]+), ([-\d.]+), ([-\d.]+)\): walked\s+([\d.]+) s.*?heading frame vx ([-+\d.]+) "
    r"vy ([-+\d.]+) m/s wz ([-+\d.]+) rad/s.*?fault (\w+)"
)


def cells(path: str) -> list[str]:
    out = []
    for m in PAT.finditer(open(path).read()):
        cmd = [float(x) for x in m.group(1, 2, 3)]
        vx, vy, wz = (float(x) for x in m.group(5, 6, 7))
        if not any(cmd):
            value = f"drift {(vx**2 + vy**2) ** 0.5:.3f}"
        else:
            value = f"{[vx, vy, wz][next(i for i, c in enumerate(cmd) if c)]:.3f}"
        if m.group(8) != "none" or float(m.group(4)) < 10.0:
            value += f" ({m.group(8)}, {m.group(4)} s)"
        out.append(value)
    return out


print("| student | model | vx 0.5 | vx 1.0 | vy 0.3 | wz 0.8 | zero |")
print("|---|---|---|---|---|---|---|")
for arg in sys.argv[1:]:
    label, _, prefix = arg.partition("=")
    for model in ("menagerie", "builtin", "builtin_d2"):
        c = cells(f"{prefix}{model}.txt")
        if model == "builtin_d2":  # vx 1.0, vy 0.3, wz 0.8 only
            c = ["", c[0], c[1], c[2], ""]
        print(f"| {label} | {model} | " + " | ".join(c) + " |")
