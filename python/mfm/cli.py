"""python -m mfm: the figures of maps and located walks (matplotlib), beside the C++ tools.

    python -m mfm map MAP --png PNG [--title T]           the map's components (Fig. 9)
    python -m mfm diff MAP_A MAP_B --png PNG              B - A on A's grid (Fig. 10)
    python -m mfm traj --rec R --traj T [...] --plot-dir D [--map MAP]
                                                          per walk D/<name>.png over its truth or
                                                          landmarks, and D/cdf.png (Figs. 13-14)

As the C++ tools, through their own OutputSet (io/text_file.hpp): all outputs or none (each is
drawn to a temporary beside it, all moved into place once every one is drawn); an existing output
is replaced only with --force and only if it is a PNG; an output is never an input. Errors: one
line, exit 1; usage, exit 2.
"""

import argparse
import sys
from pathlib import Path



class UsageError(Exception):
    pass


def _stage(out, path, fig):
    """Draws `fig` into the output set's temporary for `path`."""
    import matplotlib.pyplot as plt

    out.stage(path, lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png"))
    plt.close(fig)


def _parser():
    p = argparse.ArgumentParser(prog="python -m mfm", description="Figures of mfm maps and located walks (matplotlib).")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("map", help="draw a map's north, east, vertical and magnitude (Fig. 9)")
    m.add_argument("map")
    m.add_argument("--png", required=True)
    m.add_argument("--title", help="figure title (default: the file name)")
    m.add_argument("--force", action="store_true", help="replace the PNG if it exists")
    d = sub.add_parser("diff", help="draw map B - map A on A's grid (Fig. 10)")
    d.add_argument("map_a")
    d.add_argument("map_b")
    d.add_argument("--png", required=True)
    d.add_argument("--force", action="store_true", help="replace the PNG if it exists")
    t = sub.add_parser("traj", help="draw located walks over their reference, and the CDF of their errors")
    t.add_argument("--rec", action="append", required=True, help="recording directory (one per --traj)")
    t.add_argument("--traj", action="append", required=True, help="trajectory CSV (mfm_locate --out)")
    t.add_argument("--plot-dir", required=True, help="write <recording>.png and cdf.png here")
    t.add_argument("--map", help="draw the walks over this map's magnitude")
    t.add_argument("--reference", choices=("auto", "truth", "landmarks"), default="auto",
                   help="errors against truth.csv or landmarks.csv (auto: truth if there is one)")
    t.add_argument("--start", type=float, default=-1e300, help="truth: score from this time on [s]")
    t.add_argument("--force", action="store_true", help="replace the PNGs if they exist")
    return p


def _name(path):
    p = Path(path)
    return (p.name or p.parent.name).replace("/", "_")


def _run(args):
    import mfm
    import mfm.plots as plots

    if args.command == "map":
        with mfm.OutputSet(args.force, [args.map]) as out:
            out.declare(args.png, "png")
            m = mfm.read_map(args.map)
            _stage(out, args.png, plots.map_panels(m, args.title or _name(args.map)))
            out.commit()
    elif args.command == "diff":
        with mfm.OutputSet(args.force, [args.map_a, args.map_b]) as out:
            out.declare(args.png, "png")
            a, b = mfm.read_map(args.map_a), mfm.read_map(args.map_b)
            diff = mfm.compare_maps(a, b)
            if diff["common_cells"] == 0:
                raise RuntimeError(f"{args.map_b}: no cell in common with {args.map_a}")
            _stage(out, args.png, plots.map_difference(diff, a, f"{_name(args.map_b)} - {_name(args.map_a)}"))
            out.commit()
    else:
        if len(args.rec) != len(args.traj):
            raise UsageError(f"traj: give one --rec per --traj ({len(args.rec)} vs {len(args.traj)})")
        with mfm.OutputSet(args.force, args.rec + args.traj + ([args.map] if args.map else [])) as out:
            pngs = [Path(args.plot_dir) / f"{_name(r)}.png" for r in args.rec]
            cdf_png = Path(args.plot_dir) / "cdf.png"
            for png in pngs + [cdf_png]:
                out.declare(png, "png")
            m = mfm.read_map(args.map) if args.map else None
            errors = {}
            for rec_dir, traj_csv, png in zip(args.rec, args.traj, pngs):
                rec, traj = mfm.read_recording(rec_dir), mfm.read_trajectory(traj_csv)
                e = mfm.position_errors(traj, rec, args.reference, args.start, rec_dir, traj_csv)["error_m"]
                name = _name(rec_dir)
                errors[name] = e
                rms = mfm.error_stats(e)["rms"]
                _stage(out, png, plots.trajectories(m, {"estimate": traj}, rec, f"{name}: RMS {rms:.3f} m"))
            _stage(out, cdf_png, plots.error_cdf(errors, "CDF of position errors"))
            out.commit()


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        _run(args)
    except UsageError as e:
        parser.error(str(e))
    except (ValueError, RuntimeError, OSError) as e:
        print(f"python -m mfm {args.command}: error: {e}", file=sys.stderr)
        return 1
    return 0
