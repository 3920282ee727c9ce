#!/usr/bin/env python3
"""NumPy peer of toda's TargetMix and LiDAR distribution matching (LDM).

A straightforward, vectorised NumPy implementation of the same algorithms as
augment/target_mix.cpp and augment/distribution_matching.cpp, run on the
inputs bench/augment/target_mix_ldm_bench.cpp writes (identical scans, boxes,
sensor tables and, for TargetMix, the sectors of every run). It times every
case over the same runs, checks that each run's output point and box counts
equal the C++ ones, and prints p50 / p99 next to the C++ figures with the
ratio. Both sides time the thread's CPU time per run (on a shared machine
wall time also counts other processes' turns on the core); wall-clock
percentiles are kept in the result files too. Usually started by bench/peers/run_numpy_peer.sh.

    python3 target_mix_ldm_numpy.py DIR [--runs N]

LDM (beam matching): points go to the source sensor frame; the row is the
ring, or the source beam whose mid-beam slope boundaries bracket z / rho;
the column is the source column of atan2(y, x); each target beam inside the
source VFOV takes its nearest source row (closest pairs first, a row used
once), a source column is kept when it is the nearest to some target
column; boxes are recounted and those under min_points dropped.

TargetMix (K sectors given): source points outside every sector, target
points inside one; boxes classified against the sectors by the arc their BEV
corners subtend (inside / cut / outside); the Enhanced Mix Strategy removes
the points of cut boxes on both sides; target boxes not added by a sector are
pasted when their BEV IoU (convex polygon clipping) with every label so far
is 0, with their points, after deleting the mix points inside them; output
boxes are recounted.
"""

import argparse
import json
import math
import os
import sys
import time

import numpy as np

TWO_PI = 2.0 * math.pi


# ---------------------------------------------------------------------------
# Inputs


def load_scan(directory, name):
    xyzi = np.fromfile(os.path.join(directory, name + ".bin"), dtype=np.float32).reshape(-1, 4)
    ring = np.fromfile(os.path.join(directory, name + ".ring.bin"), dtype=np.int16)
    t = np.fromfile(os.path.join(directory, name + ".time.bin"), dtype=np.float32)
    boxes = np.loadtxt(os.path.join(directory, name + ".boxes.txt"), dtype=np.float64, ndmin=2).reshape(-1, 7)
    return {"xyzi": xyzi, "ring": ring if ring.size else None, "time": t if t.size else None, "boxes": boxes}


def gather(scan, idx):
    return {
        "xyzi": scan["xyzi"][idx],
        "ring": None if scan["ring"] is None else scan["ring"][idx],
        "time": None if scan["time"] is None else scan["time"][idx],
    }


# ---------------------------------------------------------------------------
# Boxes: points inside, BEV corners, BEV overlap


def points_in_boxes(xyz, boxes):
    """Per box, the indices of the points inside it (faces inclusive)."""
    if len(boxes) == 0 or len(xyz) == 0:
        return [np.zeros(0, dtype=np.int64) for _ in range(len(boxes))]
    x = xyz[:, 0].astype(np.float64)
    order = np.argsort(x, kind="stable")
    xs = x[order]
    out = []
    for cx, cy, cz, dx, dy, dz, h in boxes:
        hx, hy, hz = dx / 2, dy / 2, dz / 2
        c, s = math.cos(h), math.sin(h)
        ex = abs(c) * hx + abs(s) * hy
        pad = 1e-9 * (1 + ex + abs(cx))
        lo = np.searchsorted(xs, cx - ex - pad, side="left")
        hi = np.searchsorted(xs, cx + ex + pad, side="right")
        cand = order[lo:hi]
        p = xyz[cand].astype(np.float64)
        ddx, ddy, ddz = p[:, 0] - cx, p[:, 1] - cy, p[:, 2] - cz
        lx = c * ddx + s * ddy
        ly = -s * ddx + c * ddy
        inside = (np.abs(ddz) <= hz) & (np.abs(lx) <= hx) & (np.abs(ly) <= hy)
        out.append(np.sort(cand[inside]))
    return out


def bev_corners(box):
    cx, cy, _, dx, dy, _, h = box
    hx, hy = dx / 2, dy / 2
    c, s = math.cos(h), math.sin(h)
    return [(cx + c * lx - s * ly, cy + s * lx + c * ly) for lx, ly in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]


def clip(poly, a, b):
    """Sutherland-Hodgman: the part of `poly` left of the directed line a -> b."""
    out = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        sp = (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
        sq = (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0])
        if sp >= 0:
            out.append(p)
        if (sp >= 0) != (sq >= 0):
            t = sp / (sp - sq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def polygon_area(poly):
    area = 0.0
    for i in range(len(poly)):
        x0, y0 = poly[i]
        x1, y1 = poly[(i + 1) % len(poly)]
        area += x0 * y1 - x1 * y0
    return 0.5 * area


def bev_overlap_area(a, b):
    poly = bev_corners(a)
    corners_b = bev_corners(b)
    for i in range(4):
        poly = clip(poly, corners_b[i], corners_b[(i + 1) % 4])
        if not poly:
            return 0.0
    return polygon_area(poly)


def bev_iou(a, b):
    inter = bev_overlap_area(a, b)
    union = a[3] * a[4] + b[3] * b[4] - inter
    return 0.0 if union <= 0 else min(1.0, max(0.0, inter / union))


# ---------------------------------------------------------------------------
# LDM


def nearest_beam(incl_table, inclination):
    """Index of the beam nearest `inclination` (table top to bottom; ties go up)."""
    below = int(np.searchsorted(-incl_table, -inclination, side="left"))  # first beam at or below
    if below == 0:
        return 0
    if below == len(incl_table):
        return len(incl_table) - 1
    up_gap = incl_table[below - 1] - inclination
    down_gap = inclination - incl_table[below]
    return below - 1 if up_gap <= down_gap else below


def column_for_azimuth(columns, az):
    u = np.fmod(math.pi - az, TWO_PI)
    u = np.where(u < 0, u + TWO_PI, u)
    c = np.floor(u / (TWO_PI / columns)).astype(np.int64)
    return np.clip(c, 0, columns - 1)


def ldm_sampling(src, tgt):
    s_incl = np.asarray(src["inclinations"], dtype=np.float64)
    t_incl = np.asarray(tgt["inclinations"], dtype=np.float64)
    candidates = []
    for t, incl in enumerate(t_incl):
        if incl > s_incl[0] + 1e-9 or incl < s_incl[-1] - 1e-9:
            continue
        r = nearest_beam(s_incl, incl)
        candidates.append((abs(s_incl[r] - incl), t, r))
    candidates.sort(key=lambda c: c[0])  # stable: ties keep the upper target beam first
    row_to_ring = np.full(len(s_incl), -1, dtype=np.int64)
    taken = set()
    for _, t, r in candidates:
        if r in taken:
            continue
        taken.add(r)
        row_to_ring[r] = t
    t_az = math.pi - (np.arange(tgt["columns"], dtype=np.float64) + 0.5) * (TWO_PI / tgt["columns"])
    keep_column = np.zeros(src["columns"], dtype=bool)
    keep_column[column_for_azimuth(src["columns"], t_az)] = True
    return row_to_ring, keep_column


def ldm(scan, case):
    src, tgt = case["source"], case["target"]
    row_to_ring, keep_column = ldm_sampling(src, tgt)
    m = np.asarray(case["frame_to_sensor"], dtype=np.float64)
    xyz = scan["xyzi"][:, :3].astype(np.float64)
    if not np.isfinite(xyz).all():
        raise ValueError("LDM: a point has a non-finite coordinate")
    q = xyz @ m[:3, :3].T + m[:3, 3]
    if case["infer_beam"]:
        s_incl = np.asarray(src["inclinations"], dtype=np.float64)
        slopes = np.tan(0.5 * (s_incl[:-1] + s_incl[1:]))  # decreasing
        rho = np.sqrt(q[:, 0] ** 2 + q[:, 1] ** 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = q[:, 2] / rho
        row = np.searchsorted(-slopes, -slope, side="left")  # boundaries strictly above
        row = np.where(rho > 0, row, np.where(q[:, 2] >= 0, 0, len(slopes)))
    else:
        row = scan["ring"].astype(np.int64)
        if row.min(initial=0) < 0 or row.max(initial=0) >= len(src["inclinations"]):
            raise ValueError("LDM: a ring lies outside the source beam table")
    ring = row_to_ring[row]
    az = np.arctan2(q[:, 1], q[:, 0])
    u = math.pi - az
    u = np.where(u >= TWO_PI, u - TWO_PI, u)
    column = np.minimum((u * (1.0 / (TWO_PI / src["columns"]))).astype(np.int64), src["columns"] - 1)
    keep = (ring >= 0) & keep_column[column]
    idx = np.flatnonzero(keep)
    out = gather(scan, idx)
    out["ring"] = ring[idx].astype(np.int16)
    counts = np.array([len(p) for p in points_in_boxes(out["xyzi"], scan["boxes"])], dtype=np.int64)
    out["boxes"] = scan["boxes"][counts >= case["min_points"]] if len(scan["boxes"]) else scan["boxes"]
    return out


# ---------------------------------------------------------------------------
# TargetMix


def wrap_positive(a):
    r = math.fmod(a, TWO_PI)
    if r < 0:
        r += TWO_PI
    if r >= TWO_PI:
        r = 0.0
    return r


def wrap_azimuth(a):
    r = wrap_positive(a + math.pi) - math.pi
    return -math.pi if r >= math.pi else r


def point_azimuth(x, y):
    a = math.atan2(y, x)
    return -math.pi if a >= math.pi else a


def in_any_sector(xyz, sectors):
    x = xyz[:, 0].astype(np.float64)
    y = xyz[:, 1].astype(np.float64)
    if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(xyz[:, 2]).all()):
        raise ValueError("TargetMix: a point has a non-finite coordinate")
    az = np.arctan2(y, x)
    az[az >= math.pi] = -math.pi
    inside = np.zeros(len(x), dtype=bool)
    for start, width in sectors:
        if width >= TWO_PI:
            return np.ones(len(x), dtype=bool)
        rel = np.fmod(az - start, TWO_PI)
        rel = np.where(rel < 0, rel + TWO_PI, rel)
        rel = np.where(rel >= TWO_PI, 0.0, rel)
        inside |= rel < width
    return inside


def origin_in_box(box):
    cx, cy, cz, dx, dy, dz, h = box
    c, s = math.cos(h), math.sin(h)
    ddx, ddy = -cx, -cy
    return abs(c * ddx + s * ddy) <= dx / 2 and abs(-s * ddx + c * ddy) <= dy / 2


INSIDE, OUTSIDE, CUT = 0, 1, 2


def box_relation(box, sectors):
    """INSIDE one sector, CUT by a boundary, or OUTSIDE all (the arc the BEV corners subtend)."""
    everywhere = origin_in_box(box)
    if not everywhere:
        corners = bev_corners(box)
        a0 = point_azimuth(*corners[0])
        lo = hi = 0.0
        for cx, cy in corners[1:]:
            d = wrap_azimuth(point_azimuth(cx, cy) - a0)
            lo, hi = min(lo, d), max(hi, d)
        arc_start, arc_span = wrap_azimuth(a0 + lo), hi - lo
    result = OUTSIDE
    for start, width in sectors:
        if width >= TWO_PI:
            r = INSIDE
        elif everywhere:
            r = CUT
        else:
            rel = wrap_positive(arc_start - start)
            if rel + arc_span <= width:
                r = INSIDE
            elif rel < width or wrap_positive(start - arc_start) < arc_span:
                r = CUT
            else:
                r = OUTSIDE
        if r == CUT:
            return CUT
        if r == INSIDE:
            result = INSIDE
    return result


def target_mix(source, target, sectors, case):
    keep_s = ~in_any_sector(source["xyzi"], sectors)
    keep_t = in_any_sector(target["xyzi"], sectors)
    chosen = []  # boxes in output order
    cut_source, cut_target = [], []
    target_added = np.zeros(len(target["boxes"]), dtype=bool)
    for b, box in enumerate(source["boxes"]):
        r = box_relation(box, sectors)
        if r == OUTSIDE:
            chosen.append(box)
        elif r == CUT:
            cut_source.append(b)
    for b, box in enumerate(target["boxes"]):
        r = box_relation(box, sectors)
        if r == INSIDE:
            chosen.append(box)
            target_added[b] = True
        elif r == CUT:
            cut_target.append(b)
    if case["enhanced"]:
        for rows in points_in_boxes(source["xyzi"], source["boxes"][cut_source]):
            keep_s[rows] = False
        for rows in points_in_boxes(target["xyzi"], target["boxes"][cut_target]):
            keep_t[rows] = False
    if case["instance_paste"] and len(target["boxes"]):
        pasted = []
        chosen_arr = np.array(chosen, dtype=np.float64).reshape(-1, 7)
        for b, cand in enumerate(target["boxes"]):
            if target_added[b]:
                continue
            # Only boxes whose circumscribed circles meet can overlap.
            radius = 0.5 * math.hypot(cand[3], cand[4])
            if len(chosen_arr):
                dist = np.hypot(chosen_arr[:, 0] - cand[0], chosen_arr[:, 1] - cand[1])
                near = np.flatnonzero(dist <= radius + 0.5 * np.hypot(chosen_arr[:, 3], chosen_arr[:, 4]))
            else:
                near = []
            if any(bev_iou(chosen_arr[k], cand) > 0 for k in near):
                continue
            chosen.append(cand)
            chosen_arr = np.vstack([chosen_arr, cand])
            target_added[b] = True
            pasted.append(cand)
        if pasted:
            pasted = np.array(pasted)
            for rows in points_in_boxes(source["xyzi"], pasted):
                keep_s[rows] = False
            for rows in points_in_boxes(target["xyzi"], pasted):
                keep_t[rows] = True
    s_part = gather(source, np.flatnonzero(keep_s))
    t_part = gather(target, np.flatnonzero(keep_t))
    out = {}
    for key in ("xyzi", "ring", "time"):
        out[key] = None if s_part[key] is None or t_part[key] is None else np.concatenate([s_part[key], t_part[key]])
    boxes = np.array(chosen, dtype=np.float64).reshape(-1, 7)
    counts = np.array([len(p) for p in points_in_boxes(out["xyzi"], boxes)], dtype=np.int64)
    out["boxes"] = boxes[counts >= case["min_points"]]
    return out


# ---------------------------------------------------------------------------
# Runner


def percentile(sorted_ms, q):
    k = math.ceil(q * len(sorted_ms))
    return sorted_ms[min(len(sorted_ms) - 1, max(0, k - 1))]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("dir", help="folder written by target_mix_ldm_bench")
    parser.add_argument("--runs", type=int, default=0, help="runs per case (default: as many as the C++ side)")
    args = parser.parse_args()
    with open(os.path.join(args.dir, "cases.json")) as f:
        cases = json.load(f)
    with open(os.path.join(args.dir, "cpp_results.json")) as f:
        cpp = json.load(f)
    scans = {}
    results = {}
    mismatches = 0
    print(f"numpy {np.__version__}, python {sys.version.split()[0]}; CPU time per run (the thread's, both sides)")
    print("| case | input points | C++ p50 ms | C++ p99 ms | NumPy p50 ms | NumPy p99 ms | p50 ratio | p99 ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for case in cases:
        name = case["name"]
        runs = min(case["runs"], args.runs) if args.runs > 0 else case["runs"]
        if case["op"] == "ldm":
            scan = scans.setdefault(case["scan"], load_scan(args.dir, case["scan"]))
            if case["infer_beam"]:
                scan = dict(scan, ring=None)
            inputs = scan["xyzi"].shape[0]
            run = lambda r, scan=scan, case=case: ldm(scan, case)
        else:
            source = scans.setdefault(case["source_scan"], load_scan(args.dir, case["source_scan"]))
            target = scans.setdefault(case["target_scan"], load_scan(args.dir, case["target_scan"]))
            inputs = source["xyzi"].shape[0] + target["xyzi"].shape[0]
            run = lambda r, s=source, t=target, case=case: target_mix(s, t, case["sectors"][r], case)
        run(0)  # warm-up
        ms, wall_ms = [], []
        for r in range(runs):
            c0, t0 = time.thread_time(), time.perf_counter()
            out = run(r)
            wall_ms.append(1e3 * (time.perf_counter() - t0))
            ms.append(1e3 * (time.thread_time() - c0))
            want_points, want_boxes = cpp[name]["points"][r], cpp[name]["boxes"][r]
            if out["xyzi"].shape[0] != want_points or len(out["boxes"]) != want_boxes:
                mismatches += 1
                print(f"MISMATCH {name} run {r}: numpy {out['xyzi'].shape[0]} points {len(out['boxes'])} boxes, "
                      f"C++ {want_points} points {want_boxes} boxes", file=sys.stderr)
        ms_sorted = sorted(ms)
        p50, p99 = percentile(ms_sorted, 0.5), percentile(ms_sorted, 0.99)
        c50, c99 = cpp[name]["p50_ms"], cpp[name]["p99_ms"]
        results[name] = {"p50_ms": p50, "p99_ms": p99, "ms": ms,
                         "wall_p50_ms": percentile(sorted(wall_ms), 0.5), "wall_p99_ms": percentile(sorted(wall_ms), 0.99)}
        print(f"| {name} | {inputs} | {c50:.2f} | {c99:.2f} | {p50:.2f} | {p99:.2f} | {p50 / c50:.1f}x | {p99 / c99:.1f}x |",
              flush=True)
    with open(os.path.join(args.dir, "numpy_results.json"), "w") as f:
        json.dump(results, f, indent=1)
    if mismatches:
        print(f"{mismatches} runs differ from C++ in point or box counts", file=sys.stderr)
        return 1
    print("every run's output point and box counts equal the C++ ones")
    return 0


if __name__ == "__main__":
    sys.exit(main())
