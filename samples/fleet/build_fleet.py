"""Draw the sample fleet samples/fleet/fleet_200.csv (seeded: the same file every run).

    python samples/fleet/build_fleet.py [--homes 200] [--seed 13] [-o samples/fleet/fleet_200.csv]

Each home is drawn around published residential figures (see samples/fleet/README.md):

- location: 60 % ERCOT HB_HOUSTON (weather KIAH), 40 % HB_NORTH (Dallas, KDFW): the two hubs
  of samples/prices with the weather stations of samples/weather;
- p_max_kw ~ U(2.5, 6.0): the electric draw of a 2–5 ton central AC (≈ 1.0–1.2 kW per ton);
- the unit's full-power temperature lift ΔT = −γ·Pmax ~ N(30, 4) °F clipped to 20–42 °F, so
  γ = −ΔT / Pmax (°F/kW): a bigger unit in a bigger house cools the room about as much;
- ε ~ U(0.75, 0.93): time constants τ = −1 h / ln ε of 3.5 to 14 h (light to heavy construction);
- β ~ U(0.85, 1.00): the share of the envelope's heat exchange with outdoor air; the rest is with
  the attic, the slab and the ground, which stay near T_other ~ U(78, 84) °F through a Texas
  summer night, so g = (1 − β)·T_other + g_int, with internal and solar gains g_int ~ U(2, 6) °F.
  (β < 1 with a small g would pull the free-running room toward β·Tout: 66 °F on an 80 °F night,
  far below any comfort zone, which no Texas house does in August.)
- t_set_f ∈ {72, 73, 74, 75, 76} °F, comfort zone [t_set − U(1, 3), t_set + U(1.5, 3.5)] °F;
- t_initial_f empty (= t_set_f), station empty (the hub's usual station).
"""

import argparse
import csv
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
COLUMNS = ["home_id", "epsilon", "gamma_f_per_kw", "outdoor_coupling", "heat_gain_f", "p_max_kw", "comfort_min_f",
           "comfort_max_f", "t_set_f", "location", "station", "t_initial_f"]


def draw(n_homes, seed):
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_homes):
        location = "HB_HOUSTON" if rng.random() < 0.6 else "HB_NORTH"
        p_max = rng.uniform(2.5, 6.0)
        lift = float(np.clip(rng.normal(30.0, 4.0), 20.0, 42.0))
        eps = rng.uniform(0.75, 0.93)
        beta = rng.uniform(0.85, 1.00)
        gain = (1.0 - beta) * rng.uniform(78.0, 84.0) + rng.uniform(2.0, 6.0)
        t_set = float(rng.choice([72, 73, 74, 75, 76]))
        lo = t_set - rng.uniform(1.0, 3.0)
        hi = t_set + rng.uniform(1.5, 3.5)
        rows.append([f"H{i + 1:05d}", round(eps, 4), round(-lift / p_max, 4), round(beta, 4), round(gain, 3),
                     round(p_max, 3), round(lo, 2), round(hi, 2), t_set, location, "", ""])
    return rows


def write(path, rows):
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(COLUMNS)
        writer.writerows(rows)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--homes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=13)
    parser.add_argument("-o", "--output", default=str(HERE / "fleet_200.csv"))
    args = parser.parse_args(argv)
    write(args.output, draw(args.homes, args.seed))
    print(f"wrote {args.output} ({args.homes} homes, seed {args.seed})")


if __name__ == "__main__":
    main()
