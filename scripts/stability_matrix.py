#!/usr/bin/env python3
"""Writes the stability matrix's trade files, configs/stability_<liquid>_r<N>.toml, from configs/stability_drop.toml.

Each file is one liquid at one resolution (N particles per drop radius): 4 impact speeds x 4 melt options, every
run a quarter drop on a rigid wall to 3 D / v after contact, at the sound speed that keeps Mach at 0.1 (or the
liquid's own, where that is slower). The reference of each file is 50 m/s without stabilisation; every figure is
reported as its value (error kind "value"): the matrix is a table of outcomes, docs/stability.md.

    python3 scripts/stability_matrix.py          # rewrites the six files
    splat trade configs/stability_water_r8.toml --local --out /work/runs/stability_water_r8
"""
import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent
D = 50e-6  # drop diameter, m
MACH = 0.1  # the weakly compressible limit the reduced sound speed keeps (src/scene/schema.rs MACH_LIMIT)
SPEEDS = [10.0, 50.0, 200.0, 1000.0]  # m/s
RESOLUTIONS = [8, 16]  # particles per drop radius
# name: (density kg/m^3, c0 m/s, viscosity Pa s, surface tension N/m (for the wall's size only), what it stands for)
LIQUIDS = {
    "water": (1000.0, 1480.0, 1.0e-3, 0.072, "water at 20 C"),
    # The paper's melt (docs/paper_case.md), isothermal: K = E G / (3 (3G - E)) of E = 200 GPa, G = 70 GPa.
    "steel": (
        7870.0,
        (200e9 * 70e9 / (3 * (3 * 70e9 - 200e9)) / 7870.0) ** 0.5,
        5.4e-3,
        1.8,
        "the paper's molten steel",
    ),
    "glycerol": (1260.0, 1900.0, 1.0, 0.063, "a glycerol-like viscous liquid"),
}
# The wall's half-width: WALL_MARGIN times the spread radius of Pasandideh-Fard et al. (1996) at a 90 degree
# contact angle, at least D (so a slow drop has a wall under it) and at most WALL_MAX_D D (a faster drop's film
# runs off the edge, which the analytics count as particles past the substrate's edge).
WALL_MARGIN = 1.25
WALL_MAX_D = 2.0
# label: overrides; every option names the density diffusion, whose default is on (0.1, chosen from this matrix)
OPTIONS = {
    "none": ["mechanics.density_diffusion=0"],
    "AV": ["mechanics.av_alpha=0.05", "mechanics.density_diffusion=0"],
    "density diffusion": ["mechanics.density_diffusion=0.1"],
    "shifting": ["mechanics.shifting=2.0", "mechanics.density_diffusion=0"],
}
FIGURES = [
    ("energy error max", "history.energy_error_max_rel_kinetic"),
    ("energy error", "conservation.energy_error_rel_kinetic"),
    ("fallbacks max", "history.fallback_max"),
    ("max spread", "splat.max_spread_factor"),
    ("spread at end", "splat.figures.spread_factor"),
    ("fragments", "splat.max_fragments"),
    ("kinetic left", "dissipation.kinetic_energy_fraction_remaining"),
    ("viscous", "dissipation.viscosity"),
    ("AV", "dissipation.artificial_viscosity"),
    ("density diffusion", "dissipation.density_diffusion"),
]


def g(x):
    return f"{x:.6g}"


def max_spread(liquid, v):
    """Pasandideh-Fard et al. (1996) maximum spread factor, contact angle 90 degrees (1 - cos = 1)."""
    rho, _, mu, sigma, _ = LIQUIDS[liquid]
    we = rho * v * v * D / sigma
    re = rho * v * D / mu
    return ((we + 12.0) / (3.0 + 4.0 * we / re**0.5)) ** 0.5


def case(liquid, n, v):
    rho, c0, mu, _, _ = LIQUIDS[liquid]
    dx = D / 2 / n
    half = min(WALL_MAX_D * D, max(D, WALL_MARGIN * max_spread(liquid, v) * D / 2))
    # Whole lattice cells: the wall's edge on the lattice.
    half = round(half / dx) * dx
    scale = min(1.0, v / MACH / c0)
    t_end = (dx + 3 * D) / v
    return [
        f"discretisation.dx={g(dx)}",
        f"materials.liquid.density={g(rho)}",
        f"materials.liquid.bulk_modulus={g(rho * c0 * c0)}",
        f"materials.liquid.viscosity={g(mu)}",
        f"materials.liquid.sound_speed_scale={g(scale)}",
        f"bodies.0.center=[0.0,0.0,{g(D / 2 + dx)}]",
        f"bodies.0.velocity=[0.0,0.0,{g(-v)}]",
        f"bodies.1.min=[{g(-half)},{g(-half)},{g(-3 * dx)}]",
        f"bodies.1.max=[{g(half)},{g(half)},0.0]",
        f"run.t_end={g(t_end)}",
        f"run.output_interval={g(t_end / 4)}",
    ], scale


def toml_list(items):
    return "[" + ", ".join('"' + s.replace('"', '\\"') + '"' for s in items) + "]"


def write(liquid, n):
    rho, c0, mu, _, what = LIQUIDS[liquid]
    name = f"stability_{liquid}_r{n}"
    lines = [
        f"# The stability matrix: {what} (rho {g(rho)} kg/m^3, c0 {g(c0)} m/s, mu {g(mu)} Pa s), D = 50 um, R = {n} dx,",
        "# 4 speeds x 4 melt options on a rigid wall, quarter domain. Written by scripts/stability_matrix.py; docs/stability.md.",
        f"#   splat trade configs/{name}.toml --local --out /work/runs/{name}",
        f'name = "{name}"',
        'scene = "stability_drop.toml"',
        'cost = "wall_s"',
        "",
    ]
    ref_set, ref_scale = case(liquid, n, 50.0)
    lines += ["[reference]", f'label = "50 m/s none (c/c0 {g(ref_scale)})"', f"set = {toml_list(ref_set + OPTIONS['none'])}", ""]
    for v in SPEEDS:
        base, scale = case(liquid, n, v)
        for opt, extra in OPTIONS.items():
            if v == 50.0 and opt == "none":
                continue
            lines += [
                "[[settings]]",
                f'label = "{g(v)} m/s {opt} (c/c0 {g(scale)})"',
                f"set = {toml_list(base + extra)}",
                "",
            ]
    for fname, key in FIGURES:
        lines += ["[[figures]]", f'name = "{fname}"', f'key = "{key}"', 'error = "value"', ""]
    path = ROOT / "configs" / f"{name}.toml"
    path.write_text("\n".join(lines))
    return path


if __name__ == "__main__":
    for liquid in LIQUIDS:
        for n in RESOLUTIONS:
            print(write(liquid, n).relative_to(ROOT))
