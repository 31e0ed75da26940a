"""Combine the three shudder robustness studies into issue 11's verdicts, sample by sample.

    python studies/shudder_verdicts.py robust_rate_0p2.study robust_rate_3.study robust_rate_4.study [--json]

Verdicts (hps_kinematic, 2 s; "level" = median |boost force| over 1-2 s; "envelope" = its 15-30 Hz band envelope,
hpsnet.analysis.postprocess.oscillation_onset; the columns are the study's onset:boost_force metric):

* rate_3 and rate_4 shudder: the envelope reaches 10 % of the level by 2.0 s (reach_s <= 2.0), at 19-25 Hz, from a
  quiet start (its maximum over 0.3-0.5 s below 5 % of the level);
* rate_0p2 does not: the envelope never passes 5 % after 0.3 s, and stays below 2 % over 0.3-0.5 s and 1-2 s;
* order: the onset (5 % after 0.3 s) is at least 0.2 s later at 3 rad/s than at 4 rad/s.

Prints the fraction of samples meeting each verdict and all of them, and the margins (worst sample).
"""
from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path


def rows(folder):
    with open(Path(folder) / "samples.csv", newline="") as fh:
        return {int(r["sample"]): r for r in csv.DictReader(fh)}


def num(r, key):
    v = r.get(key, "")
    try:
        x = float(v)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


def shudders(r):
    reach, f, start = num(r, "boost_force_reach_s"), num(r, "boost_force_frequency_hz"), num(r, "boost_force_start")
    return r["status"] == "ok" and reach is not None and reach <= 2.0 and f is not None and 19.0 <= f <= 25.0 \
        and start is not None and start < 0.05


def quiet(r):
    peak, start = num(r, "boost_force_peak"), num(r, "boost_force_start")
    return r["status"] == "ok" and num(r, "boost_force_onset_s") is None and peak is not None and peak < 0.02 \
        and start is not None and start < 0.02


def main(argv):
    as_json = "--json" in argv
    folders = [a for a in argv if a != "--json"]
    if len(folders) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    r02, r3, r4 = (rows(f) for f in folders)
    keys = sorted(set(r02) & set(r3) & set(r4))
    v = {"rate_3": [], "rate_4": [], "rate_0p2": [], "order": [], "all": []}
    margins = {"rate_3_peak_min": math.inf, "rate_4_peak_min": math.inf, "rate_0p2_peak_max": 0.0,
               "onset_difference_min_s": math.inf, "rate_3_reach_max_s": 0.0}
    for k in keys:
        a, b, c = r3[k], r4[k], r02[k]
        s3, s4, q = shudders(a), shudders(b), quiet(c)
        o3, o4 = num(a, "boost_force_onset_s"), num(b, "boost_force_onset_s")
        order = o3 is not None and o4 is not None and o3 >= o4 + 0.2
        for name, ok in (("rate_3", s3), ("rate_4", s4), ("rate_0p2", q), ("order", order)):
            v[name].append(ok)
        v["all"].append(s3 and s4 and q and order)
        margins["rate_3_peak_min"] = min(margins["rate_3_peak_min"], num(a, "boost_force_peak") or 0.0)
        margins["rate_4_peak_min"] = min(margins["rate_4_peak_min"], num(b, "boost_force_peak") or 0.0)
        margins["rate_0p2_peak_max"] = max(margins["rate_0p2_peak_max"], num(c, "boost_force_peak") or math.inf)
        if o3 is not None and o4 is not None:
            margins["onset_difference_min_s"] = min(margins["onset_difference_min_s"], o3 - o4)
        margins["rate_3_reach_max_s"] = max(margins["rate_3_reach_max_s"], num(a, "boost_force_reach_s") or math.inf)
    out = {"samples": len(keys), "fraction": {k: (sum(x) / len(x) if x else None) for k, x in v.items()}, "margins": margins}
    if as_json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{len(keys)} samples")
        for k, x in out["fraction"].items():
            print(f"  {k:9s} {100 * x:6.1f} %")
        for k, x in margins.items():
            print(f"  {k:24s} {x:.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
