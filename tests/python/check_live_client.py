"""Checks the summary JSON of examples/python/subscribe.py, the third-party live client of a running site.

Usage: check_live_client.py SUMMARY.json [--min-tiles N] [--min-grading N] [--min-within F]
                            [--min-overview-within F] [--package]

Checks: map updates were received (updates > 0), at least --min-tiles tiles rebuilt (default 1), at least
--min-grading grading samples (default 1); of the cells the hub has not fused into since the update the
client holds (same last_update_ns), at least 99.9 % equal to the hub's within 1 mm (the quantisation: the
reconstruction, cell for cell), at least 1000 such cells; and at least --min-within (default 0.6) of all
compared cells within 5 mm (the rest moved on in the hub while the updates are paced: `surface` refines a
tile every 20 s, so on the grading demo 0.82–0.86 were within 5 mm, 0.93 when it was every 5 s); the coarse
overview received (at least one tile) and at least --min-overview-within (default 0.5) of its coarse cells
within 5 mm of a region query at its resolution (0.65-0.90 measured: a coarse tile goes out every 5 s while
the pad is graded, so the hub's coarse map moves on meanwhile); and JSON
mirror messages of the analytics keys received and parsed.
With --package the client must have run on this repository's package (sitetwin_client): edge clouds
decoded (at least one frame, and at least 10 000 points that fall on mapped cells, of which 90 % within
0.3 m of the map's height in the site frame: 1.0 measured on the grading demo, a frame left in its sensor
frame lands metres off), every map update read the same by the package as by the client's numpy decoder,
and the package's LiveMap equal to the client's map in every tile held at the same revision (at least one).
Prints 'N passed, N failed' and exits non-zero on any failure.
"""
import argparse
import json
import sys

from checks import check, finish

ap = argparse.ArgumentParser()
ap.add_argument("summary")
ap.add_argument("--min-tiles", type=int, default=1)
ap.add_argument("--min-grading", type=int, default=1)
ap.add_argument("--min-within", type=float, default=0.6)
ap.add_argument("--min-overview-within", type=float, default=0.5)
ap.add_argument("--package", action="store_true", help="require the run on the sitetwin_client package")
args = ap.parse_args()

try:
    with open(args.summary) as f:
        s = json.load(f)
except (OSError, ValueError) as e:
    sys.exit(f"error: cannot read the live client's summary {args.summary}: {e}")
missing = [k for k in ("tiles", "updates", "grading_samples", "compared_cells", "within_5mm", "unchanged_cells",
                       "unchanged_within_1mm", "overview_tiles", "overview_compared", "overview_within_5mm",
                       "json_messages")
           if k not in s]
if missing:
    sys.exit(f"error: {args.summary} lacks {', '.join(missing)}: not a subscribe.py summary")

print(f"live client: {json.dumps(s)}")
check("map updates received", s["updates"] > 0, f"updates {s['updates']}")
check(f"at least {args.min_tiles} tiles rebuilt", s["tiles"] >= args.min_tiles, f"tiles {s['tiles']}")
check(f"at least {args.min_grading} grading samples", s["grading_samples"] >= args.min_grading,
      f"grading_samples {s['grading_samples']}")
check(f"at least {args.min_within:.0%} of compared cells within 5 mm",
      s["compared_cells"] > 0 and s["within_5mm"] >= args.min_within,
      f"within_5mm {s['within_5mm']:.4f} of {s['compared_cells']} compared cells"
      + (" (no cells compared: did the site stop before the final query?)" if not s["compared_cells"] else ""))
check("the JSON mirror of the analytics keys received", s["json_messages"] > 0,
      f"json_messages {s['json_messages']} (grading_samples {s['grading_samples']})")
check("overview tiles received and compared", s["overview_tiles"] >= 1 and s["overview_compared"] > 0,
      f"overview_tiles {s['overview_tiles']}, overview_compared {s['overview_compared']}")
check(f"at least {args.min_overview_within:.0%} of the overview's coarse cells within 5 mm of the hub's",
      s["overview_within_5mm"] >= args.min_overview_within, f"overview_within_5mm {s['overview_within_5mm']:.4f}")
check("the unchanged cells equal the hub's within the 1 mm quantisation (99.9 %, >= 1000 cells)",
      s["unchanged_cells"] >= 1000 and s["unchanged_within_1mm"] >= 0.999,
      f"{s['unchanged_within_1mm']:.4f} of {s['unchanged_cells']} unchanged cells")
if args.package:
    if s.get("package") != "sitetwin_client":
        check("the client ran on the sitetwin_client package", False,
              "the summary has no package run (subscribe.py --package require)")
    else:
        check("edge clouds decoded by the package", s["cloud_frames"] > 0 and s["cloud_points"] > 0,
              f"cloud_frames {s['cloud_frames']}, cloud_points {s['cloud_points']}")
        check("the decoded clouds lie on the map in the site frame (90 % within 0.3 m, >= 10 000 points)",
              s["cloud_checked"] >= 10_000 and s["cloud_on_map"] >= 0.9,
              f"{s['cloud_on_map']:.4f} of {s['cloud_checked']} points")
        check("every map update read the same by the package and by numpy",
              s["package_decoded"] >= s["updates"] > 0 and s["package_mismatches"] == 0,
              f"package_decoded {s['package_decoded']}, updates {s['updates']}, "
              f"mismatches {s['package_mismatches']}")
        check("the package's LiveMap equals the client's map tile for tile",
              s["package_tiles_compared"] >= 1 and s["package_tiles_equal"] == s["package_tiles_compared"],
              f"{s['package_tiles_equal']} of {s['package_tiles_compared']} tiles equal")
        check("no package decode errors", s["package_errors"] == 0, f"package_errors {s['package_errors']}")
finish()
