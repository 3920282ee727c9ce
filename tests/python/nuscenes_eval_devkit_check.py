#!/usr/bin/env python3
"""Cross-checks `toda eval nuscenes` against the official nuScenes devkit.

    nuscenes_eval_devkit_check.py TODA_EXE [--seeds N] [--samples N]
                                  [--dataroot DIR --version V]

For each seed, draws a random ground-truth set and a random prediction set
in the devkit's DetectionBox serialisation: several classes (with the ones
whose TP errors the devkit leaves undefined), boxes near and beyond the
class ranges, ground truth with zero points, NaN ground-truth velocities,
missing attributes, near and far misses, false positives, sample orders
that differ between the two files, and, for every other seed, scores on a
coarse grid so that many tie. The devkit evaluates them with its own
functions (EvalBoxes.deserialize, filter_eval_boxes, accumulate, calc_ap,
calc_tp, DetectionMetrics: what DetectionEval.evaluate runs, without a
dataroot; the sample table is a stub without bike racks), `toda eval
nuscenes --json` evaluates the same files, and every metric of
metrics_summary.json must agree to 1e-6: label_aps, mean_dist_aps, mean_ap,
label_tp_errors, tp_errors, tp_scores and nd_score, over the ten official
classes and over cars alone (--classes car).

With --dataroot (a nuScenes-format dataset, e.g. written by `toda synth`),
the ground truth also comes straight from the tables: the script first
gives the dataset what real nuScenes has and the synthetic one lacks
(attributes on most annotations, some pedestrians turned into bicycles, a
bicycle rack around one of them), then the devkit builds the ground truth
with load_gt_of_sample_tokens, add_center_dist and the real
filter_eval_boxes (bike racks included), predictions (without
ego_translation, as real results files) get add_center_dist, and
`toda eval nuscenes --dataroot DIR --version V --pred P --json` must agree.
The tables are modified in place: pass a scratch copy.

Exit status: 0 when everything agrees, 1 on a mismatch or a failed run,
2 when the devkit cannot be imported.
"""

import argparse
import contextlib
import io
import json
import math
import os
import random
import subprocess
import sys
import tempfile

TOLERANCE = 1e-6
CLASSES = ["car", "truck", "pedestrian", "bicycle", "traffic_cone", "barrier"]
ATTRIBUTES = {
    "car": ["vehicle.moving", "vehicle.parked", "vehicle.stopped"],
    "truck": ["vehicle.moving", "vehicle.parked"],
    "pedestrian": ["pedestrian.moving", "pedestrian.standing"],
    "bicycle": ["cycle.with_rider", "cycle.without_rider"],
    "traffic_cone": [""],
    "barrier": [""],
}
SIZES = {"car": (1.9, 4.6, 1.7), "truck": (2.5, 7.0, 3.0), "pedestrian": (0.7, 0.7, 1.8),
         "bicycle": (0.6, 1.7, 1.3), "traffic_cone": (0.4, 0.4, 1.0), "barrier": (2.5, 0.5, 1.0)}
RANGES = {"car": 50, "truck": 50, "pedestrian": 40, "bicycle": 40, "traffic_cone": 30, "barrier": 30}


def quaternion(rng, yaw):
    # A yaw rotation, sometimes with a small tilt (the devkit takes the yaw of the x axis).
    roll = rng.uniform(-0.05, 0.05) if rng.random() < 0.3 else 0.0
    cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    return [cy * cr, cy * sr, sy * sr, sy * cr]  # yaw(z) * roll(x), (w, x, y, z)


def random_sets(seed, num_samples):
    rng = random.Random(seed)
    coarse = seed % 2 == 1  # scores on a 0.05 grid: many ties
    gt, pred = {}, {}
    tokens = [f"s{seed}_{i:03d}" for i in range(num_samples)]
    for token in tokens:
        ego = [rng.uniform(-500, 500), rng.uniform(-500, 500), 0.0]
        gt_boxes, pred_boxes = [], []
        for _ in range(rng.randint(0, 14)):
            name = rng.choice(CLASSES)
            dist = rng.uniform(1, RANGES[name] * 1.2)
            angle = rng.uniform(-math.pi, math.pi)
            rel = [dist * math.cos(angle), dist * math.sin(angle), rng.uniform(-1, 2)]
            translation = [ego[k] + rel[k] for k in range(3)]
            size = [s * rng.uniform(0.8, 1.2) for s in SIZES[name]]
            yaw = rng.uniform(-math.pi, math.pi)
            velocity = [rng.uniform(-10, 10), rng.uniform(-10, 10)]
            if rng.random() < 0.1:
                velocity = [float("nan"), float("nan")]
            attribute = rng.choice(ATTRIBUTES[name]) if rng.random() < 0.9 else ""
            num_pts = 0 if rng.random() < 0.1 else rng.randint(1, 300)
            gt_boxes.append({"sample_token": token, "translation": translation, "size": size,
                             "rotation": quaternion(rng, yaw), "velocity": velocity, "ego_translation": rel,
                             "num_pts": num_pts, "detection_name": name, "detection_score": -1.0,
                             "attribute_name": attribute})
            # A detection of it: usually, with noise from centimetres to metres.
            if rng.random() < 0.8:
                noise = rng.choice([0.02, 0.05, 0.1, 0.3, 0.8, 1.5, 3.0])
                p_rel = [rel[0] + rng.gauss(0, noise), rel[1] + rng.gauss(0, noise), rel[2] + rng.gauss(0, 0.2)]
                p_name = name if rng.random() < 0.9 else rng.choice(CLASSES)
                p_attr = rng.choice(ATTRIBUTES[p_name])
                p_vel = [v + rng.gauss(0, 1) if not math.isnan(v) else rng.uniform(-3, 3) for v in velocity]
                pred_boxes.append(make_pred(rng, token, ego, p_rel, [s * rng.uniform(0.85, 1.15) for s in size],
                                            yaw + rng.gauss(0, 0.3) + (math.pi if rng.random() < 0.1 else 0),
                                            p_vel, p_name, p_attr, coarse, quality=1 - min(noise, 1.0)))
        for _ in range(rng.randint(0, 6)):  # false positives, some beyond range
            name = rng.choice(CLASSES)
            dist = rng.uniform(1, 60)
            angle = rng.uniform(-math.pi, math.pi)
            rel = [dist * math.cos(angle), dist * math.sin(angle), rng.uniform(-1, 2)]
            pred_boxes.append(make_pred(rng, token, ego, rel, list(SIZES[name]), rng.uniform(-math.pi, math.pi),
                                        [rng.uniform(-5, 5), rng.uniform(-5, 5)], name,
                                        rng.choice(ATTRIBUTES[name]), coarse))
        rng.shuffle(pred_boxes)
        gt[token] = gt_boxes
        pred[token] = pred_boxes
    pred_order = tokens[:]
    rng.shuffle(pred_order)
    pred = {t: pred[t] for t in pred_order}
    return gt, pred


def make_pred(rng, token, ego, rel, size, yaw, velocity, name, attribute, coarse, quality=0.0):
    # Better detections tend to score higher, so that precision varies along the curve.
    score = min(1.0, max(0.01, 0.6 * quality + rng.uniform(0.0, 0.4)))
    if coarse:
        score = max(0.05, round(score / 0.05) * 0.05)
    box = {"sample_token": token, "translation": [ego[k] + rel[k] for k in range(3)], "size": size,
           "rotation": quaternion(rng, yaw), "velocity": velocity, "ego_translation": rel,
           "detection_name": name, "detection_score": float(score), "attribute_name": attribute}
    if rng.random() < 0.05:
        box["num_pts"] = 0  # the devkit filters predictions by num_pts too when they carry it
    return box


class SampleTableStub:
    """What filter_eval_boxes asks of a NuScenes object: samples without annotations (no bike racks)."""

    def get(self, table, token):
        assert table == "sample", table
        return {"anns": []}


def devkit_summary(gt_path, pred_path, class_names):
    import numpy as np
    from nuscenes.eval.common.config import config_factory
    from nuscenes.eval.common.data_classes import EvalBoxes
    from nuscenes.eval.common.loaders import filter_eval_boxes
    from nuscenes.eval.detection.algo import accumulate, calc_ap, calc_tp
    from nuscenes.eval.detection.constants import TP_METRICS
    from nuscenes.eval.detection.data_classes import DetectionBox, DetectionMetrics

    cfg = config_factory("detection_cvpr_2019")
    with open(gt_path) as f:
        gt = EvalBoxes.deserialize(json.load(f)["results"], DetectionBox)
    with open(pred_path) as f:
        pred = EvalBoxes.deserialize(json.load(f)["results"], DetectionBox)
    stub = SampleTableStub()
    gt = filter_eval_boxes(stub, gt, cfg.class_range)
    pred = filter_eval_boxes(stub, pred, cfg.class_range)
    cfg.class_names = class_names
    metrics = DetectionMetrics(cfg)
    for class_name in class_names:
        for dist_th in cfg.dist_ths:
            md = accumulate(gt, pred, class_name, cfg.dist_fcn_callable, dist_th)
            metrics.add_label_ap(class_name, dist_th, calc_ap(md, cfg.min_recall, cfg.min_precision))
        md = accumulate(gt, pred, class_name, cfg.dist_fcn_callable, cfg.dist_th_tp)
        for metric_name in TP_METRICS:  # the NaN rules of DetectionEval.evaluate
            if class_name in ["traffic_cone"] and metric_name in ["attr_err", "vel_err", "orient_err"]:
                tp = np.nan
            elif class_name in ["barrier"] and metric_name in ["attr_err", "vel_err"]:
                tp = np.nan
            else:
                tp = calc_tp(md, cfg.min_recall, metric_name)
            metrics.add_label_tp(class_name, metric_name, tp)
    return json.loads(json.dumps(metrics.serialize(), default=float).replace("NaN", "null"))


def enrich_tables(version_dir, rng):
    """Attributes, bicycles and a bicycle rack for a synthetic dataset (in place)."""
    def load(name):
        with open(os.path.join(version_dir, name + ".json")) as f:
            return json.load(f)

    def save(name, records):
        with open(os.path.join(version_dir, name + ".json"), "w") as f:
            json.dump(records, f)

    attributes, categories = load("attribute"), load("category")
    instances, annotations = load("instance"), load("sample_annotation")
    names = {"at_moving": "vehicle.moving", "at_parked": "vehicle.parked", "at_ped": "pedestrian.moving",
             "at_rider": "cycle.with_rider"}
    attributes += [{"token": t, "name": n, "description": ""} for t, n in names.items()]
    categories += [{"token": "cat_bicycle", "name": "vehicle.bicycle", "description": ""},
                   {"token": "cat_rack", "name": "static_object.bicycle_rack", "description": ""}]
    by_token = {c["token"]: c["name"] for c in categories}
    bicycles = set()
    for inst in instances:
        if by_token[inst["category_token"]] == "human.pedestrian.adult" and rng.random() < 0.4:
            inst["category_token"] = "cat_bicycle"
            bicycles.add(inst["token"])
    kind = {inst["token"]: by_token[inst["category_token"]] for inst in instances}
    for a in annotations:
        name = kind[a["instance_token"]]
        if rng.random() < 0.85:
            a["attribute_tokens"] = [{"vehicle.car": rng.choice(["at_moving", "at_parked"]),
                                      "human.pedestrian.adult": "at_ped", "vehicle.bicycle": "at_rider"}[name]]
    racked = [a for a in annotations if a["instance_token"] in bicycles]
    if racked:
        bike = racked[0]
        rack = {"token": "ann_rack", "sample_token": bike["sample_token"], "instance_token": "inst_rack",
                "visibility_token": "", "attribute_tokens": [], "translation": list(bike["translation"]),
                "size": [3.0, 3.0, 3.0], "rotation": [1.0, 0.0, 0.0, 0.0], "prev": "", "next": "",
                "num_lidar_pts": 0, "num_radar_pts": 0}
        annotations.append(rack)
        instances.append({"token": "inst_rack", "category_token": "cat_rack", "nbr_annotations": 1,
                          "first_annotation_token": "ann_rack", "last_annotation_token": "ann_rack"})
    save("attribute", attributes)
    save("category", categories)
    save("instance", instances)
    save("sample_annotation", annotations)
    return len(racked)


def predictions_from(gt, rng, coarse):
    """Noisy detections of the devkit's ground truth, plus false positives, without ego_translation."""
    pred = {}
    for token, boxes in gt.items():
        out = []
        for b in boxes:
            if rng.random() < 0.2:
                continue
            noise = rng.choice([0.02, 0.1, 0.3, 0.8, 2.0])
            translation = [b["translation"][0] + rng.gauss(0, noise), b["translation"][1] + rng.gauss(0, noise),
                           b["translation"][2]]
            velocity = [rng.uniform(-3, 3) if math.isnan(v) else v + rng.gauss(0, 0.5) for v in b["velocity"]]
            name = b["detection_name"]
            attribute = rng.choice(ATTRIBUTES.get(name, [""]))
            box = make_pred(rng, token, [0, 0, 0], translation, [s * rng.uniform(0.9, 1.1) for s in b["size"]],
                            rng.uniform(-math.pi, math.pi), velocity, name, attribute, coarse,
                            quality=1 - min(noise, 1.0))
            out.append(box)
        if boxes:  # a false positive next to a real box, and a bicycle on it (racked bicycles are dropped)
            b = boxes[0]
            out.append(make_pred(rng, token, [0, 0, 0], [b["translation"][0] + 5, b["translation"][1], 0],
                                 [0.7, 1.7, 1.3], 0.0, [0.0, 0.0], "bicycle", "cycle.with_rider", coarse))
        for box in out:
            box.pop("ego_translation")
            box.pop("num_pts", None)
        pred[token] = out
    return pred


def devkit_dataroot_summary(nusc, pred_path):
    import numpy as np
    from nuscenes.eval.common.config import config_factory
    from nuscenes.eval.common.data_classes import EvalBoxes
    from nuscenes.eval.common.loaders import add_center_dist, filter_eval_boxes, load_gt_of_sample_tokens
    from nuscenes.eval.detection.algo import accumulate, calc_ap, calc_tp
    from nuscenes.eval.detection.constants import TP_METRICS
    from nuscenes.eval.detection.data_classes import DetectionBox, DetectionMetrics

    cfg = config_factory("detection_cvpr_2019")
    tokens = [s["token"] for s in nusc.sample]
    with contextlib.redirect_stderr(io.StringIO()):  # its progress bar
        gt = add_center_dist(nusc, load_gt_of_sample_tokens(nusc, tokens, DetectionBox))
    with open(pred_path) as f:
        pred = add_center_dist(nusc, EvalBoxes.deserialize(json.load(f)["results"], DetectionBox))
    gt = filter_eval_boxes(nusc, gt, cfg.class_range)
    pred = filter_eval_boxes(nusc, pred, cfg.class_range)
    metrics = DetectionMetrics(cfg)
    for class_name in cfg.class_names:
        for dist_th in cfg.dist_ths:
            md = accumulate(gt, pred, class_name, cfg.dist_fcn_callable, dist_th)
            metrics.add_label_ap(class_name, dist_th, calc_ap(md, cfg.min_recall, cfg.min_precision))
        md = accumulate(gt, pred, class_name, cfg.dist_fcn_callable, cfg.dist_th_tp)
        for metric_name in TP_METRICS:
            if class_name in ["traffic_cone"] and metric_name in ["attr_err", "vel_err", "orient_err"]:
                tp = np.nan
            elif class_name in ["barrier"] and metric_name in ["attr_err", "vel_err"]:
                tp = np.nan
            else:
                tp = calc_tp(md, cfg.min_recall, metric_name)
            metrics.add_label_tp(class_name, metric_name, tp)
    return json.loads(json.dumps(metrics.serialize(), default=float).replace("NaN", "null")), gt


def check_dataroot(toda, dataroot, version, work, problems):
    from nuscenes.eval.common.data_classes import EvalBoxes
    from nuscenes.eval.common.loaders import load_gt_of_sample_tokens
    from nuscenes.eval.detection.data_classes import DetectionBox
    from nuscenes.nuscenes import NuScenes

    rng = random.Random(1234)
    racked = enrich_tables(os.path.join(dataroot, version), rng)
    nusc = NuScenes(version=version, dataroot=dataroot, verbose=False)
    tokens = [s["token"] for s in nusc.sample]
    with contextlib.redirect_stderr(io.StringIO()):
        gt = load_gt_of_sample_tokens(nusc, tokens, DetectionBox).serialize()
    checked = 0
    for seed in range(2):
        pred = predictions_from(gt, random.Random(seed), coarse=seed == 1)
        order = list(pred)
        random.Random(seed).shuffle(order)
        pred_path = os.path.join(work, "dataroot_pred.json")
        with open(pred_path, "w") as f:
            json.dump({"meta": {"use_lidar": True}, "results": {t: pred[t] for t in order}}, f)
        run = subprocess.run([toda, "eval", "nuscenes", "--dataroot", dataroot, "--version", version, "--pred",
                              pred_path, "--json"], capture_output=True, text=True)
        if run.returncode != 0:
            problems.append(f"dataroot seed {seed}: toda exited {run.returncode}: {run.stderr.strip()}")
            continue
        theirs, filtered = devkit_dataroot_summary(nusc, pred_path)
        before = len(problems)
        compare(theirs, json.loads(run.stdout), f"dataroot seed {seed}", problems)
        checked += 1
        if len(problems) == before:
            print(f"dataroot seed {seed}: agree ({len(EvalBoxes.serialize(filtered))} samples, "
                  f"{len(filtered.all)} ground-truth boxes after filtering, {racked} bicycle annotations, "
                  f"mAP {theirs['mean_ap']:.6f}, NDS {theirs['nd_score']:.6f})")
    return checked


def compare(expected, actual, path, problems):
    if isinstance(expected, dict):
        for key, value in expected.items():
            if key in ("eval_time", "cfg"):
                continue
            if key not in actual:
                problems.append(f"{path}.{key}: missing in toda's output")
                continue
            compare(value, actual[key], f"{path}.{key}", problems)
        return
    if expected is None or actual is None:
        if expected is not actual:
            problems.append(f"{path}: devkit {expected}, toda {actual}")
        return
    if not abs(float(expected) - float(actual)) <= TOLERANCE:
        problems.append(f"{path}: devkit {expected!r}, toda {actual!r}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("toda")
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--dataroot")
    parser.add_argument("--version", default="v1.0-trainval")
    args = parser.parse_args()
    try:
        import nuscenes.eval.detection.algo  # noqa: F401
    except ImportError as error:
        print(f"nuscenes_eval_devkit_check: cannot import the nuScenes devkit: {error}", file=sys.stderr)
        return 2

    problems = []
    checked = 0
    with tempfile.TemporaryDirectory() as work:
        for seed in range(args.seeds):
            gt, pred = random_sets(seed, args.samples)
            gt_path, pred_path = os.path.join(work, "gt.json"), os.path.join(work, "pred.json")
            with open(gt_path, "w") as f:
                json.dump({"results": gt}, f)  # NaN velocities as Python writes them
            with open(pred_path, "w") as f:
                json.dump({"meta": {"use_lidar": True, "use_camera": False, "use_radar": False, "use_map": False,
                                    "use_external": False}, "results": pred}, f)
            for label, classes, extra in (("all classes", None, []), ("car only", ["car"], ["--classes", "car"])):
                run = subprocess.run([args.toda, "eval", "nuscenes", "--gt", gt_path, "--pred", pred_path, "--json"]
                                     + extra, capture_output=True, text=True)
                if run.returncode != 0:
                    problems.append(f"seed {seed} {label}: toda exited {run.returncode}: {run.stderr.strip()}")
                    continue
                ours = json.loads(run.stdout)
                from nuscenes.eval.detection.constants import DETECTION_NAMES
                theirs = devkit_summary(gt_path, pred_path, classes or list(DETECTION_NAMES))
                before = len(problems)
                compare(theirs, ours, f"seed {seed} {label}", problems)
                checked += 1
                if len(problems) == before:
                    print(f"seed {seed} {label}: agree (mAP {theirs['mean_ap']:.6f}, NDS {theirs['nd_score']:.6f}, "
                          f"car AP {theirs['mean_dist_aps']['car']:.6f})")
        if args.dataroot:
            checked += check_dataroot(args.toda, args.dataroot, args.version, work, problems)
    for p in problems[:40]:
        print("MISMATCH " + p, file=sys.stderr)
    if problems:
        print(f"nuscenes_eval_devkit_check: {len(problems)} mismatches", file=sys.stderr)
        return 1
    print(f"nuscenes_eval_devkit_check: {checked} evaluations agree with the devkit to {TOLERANCE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
