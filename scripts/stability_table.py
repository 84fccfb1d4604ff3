#!/usr/bin/env python3
"""Collects the stability matrix (docs/stability.md) from the trade folders that `splat trade` wrote for the files of
scripts/stability_matrix.py: a markdown table per liquid and resolution on stdout, and the heat map of outcome and
energy error as an SVG.

    python3 scripts/stability_table.py /work/runs docs/stability_map.svg

RUNS holds stability_<liquid>_r<N>/trade.json (`splat trade --collect` writes it for a folder whose runs are not
all done; a folder that is missing, or a run there that has not ended, is a cell marked "not run"). A cell is green when the run completed with its largest energy error within GOAL of KE0,
orange above it, red above 10 GOAL, grey when the run did not complete; its text is the largest energy error and
the maximum spread over Pasandideh-Fard's estimate.
"""
import json
import math
import pathlib
import re
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from stability_matrix import LIQUIDS, OPTIONS, RESOLUTIONS, SPEEDS, max_spread  # noqa: E402

GOAL = 1e-3  # the energy goal of the matrix, of KE0 (docs/stability.md)
SPREAD_BAND = 0.10  # "within 10 %" of the correlation
LABEL = re.compile(r"^(?P<v>[0-9.e+]+) m/s (?P<opt>.+) \(c/c0 (?P<c>[0-9.e+-]+)\)$")


def load(runs, liquid, n):
    """{(speed, option): row} of one trade folder, with the figures by name."""
    path = pathlib.Path(runs) / f"stability_{liquid}_r{n}" / "trade.json"
    if not path.is_file():
        return {}
    t = json.loads(path.read_text())
    names = [f["name"] for f in t["figures"]]
    out = {}
    for row in t["rows"]:
        m = LABEL.match(row["label"])
        if not m:
            continue
        if row.get("status") in ("not run", "running", "interrupted"):
            continue  # not (yet) an outcome: the run has not ended
        figs = {name: f.get("value") for name, f in zip(names, row.get("figures") or [])}
        out[(float(m["v"]), m["opt"])] = dict(row, c=float(m["c"]), fig=figs)
    return out


def fmt(x, digits=2):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if x == 0:
        return "0"
    if abs(x) >= 0.01 and abs(x) < 1000:
        return f"{x:.{digits + 1}g}"
    return f"{x:.{digits - 1}e}".replace("e-0", "e-").replace("e+0", "e")


def taken(row, opt):
    f = row["fig"]
    if opt == "AV":
        return f.get("AV")
    if opt == "density diffusion":
        return f.get("density diffusion")
    return None


def table(liquid, n, rows):
    head = (
        "| v (m/s) | option | c/c0 | status | steps | wall (s) | energy error max / end (KE0) | fallbacks max "
        "| max spread (Pasandideh-Fard) | fragments | kinetic left | viscous (KE0) | taken by the option (KE0) |"
    )
    lines = [head, "|" + "---|" * 13]
    for v in SPEEDS:
        for opt in OPTIONS:
            r = rows.get((v, opt))
            pf = max_spread(liquid, v)
            if r is None:
                lines.append(f"| {v:g} | {opt} | | not run | | | | | ({pf:.2f}) | | | | |")
                continue
            f = r["fig"]
            lines.append(
                f"| {v:g} | {opt} | {r['c']:.3g} | {r['status']} | {r.get('steps', '')} | {r['wall_s']:.0f} "
                f"| {fmt(f.get('energy error max'))} / {fmt(f.get('energy error'))} | {fmt(f.get('fallbacks max'), 3)} "
                f"| {fmt(f.get('max spread'))} ({pf:.2f}) | {fmt(f.get('fragments'), 3)} | {fmt(f.get('kinetic left'))} "
                f"| {fmt(f.get('viscous'))} | {fmt(taken(r, opt))} |"
            )
    return "\n".join(lines)


def colour(r):
    if r is None:
        return "#ffffff"
    if r["status"] != "completed":
        return "#9e9e9e"
    e = r["fig"].get("energy error max")
    if e is None or not math.isfinite(e):
        return "#9e9e9e"
    if e <= GOAL:
        return "#4caf50"
    if e <= 10 * GOAL:
        return "#ffb74d"
    return "#e53935"


def svg(data):
    cw, ch, lw, top = 64, 40, 120, 64
    cols = [(v, o) for v in SPEEDS for o in OPTIONS]
    w = lw + cw * len(cols) + 10
    rows = [(liq, n) for liq in LIQUIDS for n in RESOLUTIONS]
    h = top + ch * len(rows) + 60
    s = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">',
        f'<rect width="{w}" height="{h}" fill="white"/>',
    ]
    short = {"none": "none", "AV": "AV", "density diffusion": "DD", "shifting": "shift"}
    for k, v in enumerate(SPEEDS):
        x = lw + cw * len(OPTIONS) * k
        s.append(f'<text x="{x + cw * len(OPTIONS) / 2}" y="18" text-anchor="middle" font-size="13">{v:g} m/s</text>')
        for j, o in enumerate(OPTIONS):
            s.append(f'<text x="{x + cw * j + cw / 2}" y="{top - 10}" text-anchor="middle">{short[o]}</text>')
    for i, (liq, n) in enumerate(rows):
        y = top + ch * i
        s.append(f'<text x="{lw - 8}" y="{y + ch / 2 + 4}" text-anchor="end">{liq}, R = {n} dx</text>')
        for j, (v, o) in enumerate(cols):
            r = data[(liq, n)].get((v, o))
            x = lw + cw * j
            s.append(f'<rect x="{x}" y="{y}" width="{cw}" height="{ch}" fill="{colour(r)}" stroke="white"/>')
            if r is None:
                s.append(f'<text x="{x + cw / 2}" y="{y + ch / 2 + 4}" text-anchor="middle" fill="#999">not run</text>')
                continue
            e = r["fig"].get("energy error max")
            sp = r["fig"].get("max spread")
            ratio = sp / max_spread(liq, v) if sp else None
            s.append(f'<text x="{x + cw / 2}" y="{y + 16}" text-anchor="middle">{fmt(e, 1)}</text>')
            if ratio is not None:
                mark = " *" if abs(ratio - 1) <= SPREAD_BAND else ""
                s.append(f'<text x="{x + cw / 2}" y="{y + 31}" text-anchor="middle">{ratio:.2f}{mark}</text>')
    y = top + ch * len(rows) + 20
    legend = [
        ("#4caf50", f"energy error max &lt;= {GOAL:g} KE0"),
        ("#ffb74d", f"&lt;= {10 * GOAL:g}"),
        ("#e53935", f"&gt; {10 * GOAL:g}"),
        ("#9e9e9e", "did not complete"),
    ]
    x = lw
    for c, text in legend:
        s.append(f'<rect x="{x}" y="{y - 10}" width="12" height="12" fill="{c}"/>')
        s.append(f'<text x="{x + 16}" y="{y}">{text}</text>')
        x += 40 + 6 * len(text.replace("&lt;", "<").replace("&gt;", ">"))
    s.append(
        f'<text x="{lw}" y="{y + 20}">top: largest energy error (KE0); bottom: maximum spread / Pasandideh-Fard '
        f"(* within {SPREAD_BAND:.0%})</text>"
    )
    s.append("</svg>")
    return "\n".join(s) + "\n"


def main():
    runs = sys.argv[1] if len(sys.argv) > 1 else "/work/runs"
    out = sys.argv[2] if len(sys.argv) > 2 else None
    data = {(liq, n): load(runs, liq, n) for liq in LIQUIDS for n in RESOLUTIONS}
    for (liq, n), rows in data.items():
        print(f"### {liq}, R = {n} dx\n")
        print(table(liq, n, rows) + "\n")
    if out:
        pathlib.Path(out).write_text(svg(data))


if __name__ == "__main__":
    main()
