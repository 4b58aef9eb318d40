"""The paper's protocol on a simulated scenario (docs/results.md, "Simulation, the paper's protocol"):
one map from the survey, every test walk located from its true pose at 4 s in each mode, scored
against its truth from then on: the rows of Table III."""

from pathlib import Path

import numpy as np

from . import MODES, build_map, error_stats, locate, position_errors, read_recording, true_start


def survey_map(scenario_dir, radius_m=1.5, vertical_uT=-32.55):
    """The survey's map as in docs/results.md: P-POS poses, bias by Eqs. 1-5 with the floor's
    vertical field, Eq. 6 radius 1.5 m."""
    return build_map([Path(scenario_dir) / "survey"], radius_m=radius_m, vertical_uT=vertical_uT)


def table3(scenario_dir, map_=None, modes=MODES, start_s=4.0, walks=None):
    """RMS error [m] per test walk and mode: {walk: {mode: rms}}. `walks` (names under tests/)
    defaults to all of them; `map_` to survey_map(scenario_dir)."""
    scenario_dir = Path(scenario_dir)
    if map_ is None:
        map_ = survey_map(scenario_dir)
    names = walks if walks is not None else sorted(p.name for p in (scenario_dir / "tests").iterdir() if p.is_dir())
    rows = {}
    for name in names:
        rec = read_recording(scenario_dir / "tests" / name)
        t0, x, y, heading_deg = true_start(rec, start_s)
        rows[name] = {}
        for mode in modes:
            res = locate(rec, map_, mode=mode, init=(x, y, heading_deg), init_time=t0)
            rows[name][mode] = error_stats(position_errors(res, rec, "truth", start_s)["error_m"])["rms"]
    return rows


def mean_row(rows, modes=MODES):
    """The last row of Table III: the mean over the walks of their RMS, per mode."""
    return {m: float(np.mean([r[m] for r in rows.values()])) for m in modes}


def format_table(rows, modes=MODES):
    """A Markdown table of table3()'s rows and their mean."""
    head = "| walk | " + " | ".join(modes) + " |\n|---|" + "---|" * len(modes) + "\n"
    body = "".join(f"| {w} | " + " | ".join(f"{r[m]:.3f}" for m in modes) + " |\n" for w, r in rows.items())
    mean = mean_row(rows, modes)
    return head + body + "| **mean of RMS** | " + " | ".join(f"**{mean[m]:.3f}**" for m in modes) + " |\n"
