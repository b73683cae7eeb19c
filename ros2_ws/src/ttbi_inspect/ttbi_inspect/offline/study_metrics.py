"""The figures of the finder's study, per category of passes (evaluate.py), from its results.

Every figure is over the category's cases that the finder answered (a refused pass counts in
``refused``); a figure without cases is None. Errors: position (m) of the detected defects, depth
(% of the true depth) of those sized, over all of them and over those whose depth the finder
calls resolved (size.RESOLVED_RANGE_RATIO: a narrow 95 % range), the speed's relative error at
mid-pass and the leading axle's error at t = 0 (m) of every pass whose kinematics were estimated
(cases.kinematics_errors).
"""

from __future__ import annotations

import numpy as np

from ..estimator import size


def _pct(values, p):
    return float(np.percentile(values, p)) if len(values) else None


def _share(flags):
    return float(np.mean(flags)) if len(flags) else None


def metrics(results: list) -> dict:
    """The figures of one category's results (module doc)."""
    answered = [r for r in results if r["estimate"]]
    d = [r for r in answered if r["case"]["rssi"]]
    f = [r for r in answered if not r["case"]["rssi"]]
    hit = [r for r in d if r["estimate"]["rssi_present"]]
    sized = [r for r in hit if r["estimate"]["depth_m"] is not None]
    pos = np.array([abs(r["estimate"]["position_m"] - r["case"]["rssi"]["position_m"]) for r in hit])
    true_d = np.array([abs(r["case"]["rssi"]["amplitude_m"]) for r in sized])
    dep = np.array([r["estimate"]["depth_m"] for r in sized])
    dr = np.array([r["estimate"]["depth_range_m"] for r in sized]).reshape(-1, 2)
    kind = [r["estimate"]["kind"] == ("cavity" if r["case"]["rssi"]["amplitude_m"] < 0 else "bulge") for r in sized]
    kin = [r["kinematics"] for r in answered if r.get("kinematics") and r["kinematics"]["estimated"]]
    speed = np.array([abs(k["speed_error"]) for k in kin])
    x0 = np.array([abs(k["x0_error_m"]) for k in kin])
    dep_pct = 100.0 * np.abs(dep - true_d) / np.maximum(true_d, 1e-12)
    resolved = np.array([size.depth_is_resolved(r) for r in dr], dtype=bool)
    in_range = (true_d >= dr[:, 0]) & (true_d <= dr[:, 1])
    return {"cases": len(results), "refused": len(results) - len(answered),
            "defect_cases": len(d), "detected": len(hit), "detection_rate": len(hit) / len(d) if d else None,
            "sized": len(sized), "defect_free_cases": len(f),
            "false_alarms": sum(r["estimate"]["rssi_present"] for r in f),
            "position_error_median_m": _pct(pos, 50), "position_error_p90_m": _pct(pos, 90),
            "position_error_max_m": float(pos.max()) if pos.size else None,
            "depth_error_median_pct": _pct(dep_pct, 50), "depth_error_p90_pct": _pct(dep_pct, 90),
            "depth_in_range": _share(in_range),
            "depth_resolved_share": _share(resolved), "depth_resolved_error_median_pct": _pct(dep_pct[resolved], 50),
            "depth_resolved_error_p90_pct": _pct(dep_pct[resolved], 90),
            "depth_resolved_in_range": _share(in_range[resolved]),
            "depth_unresolved_above_lower_end": _share(true_d[~resolved] >= dr[~resolved, 0]),
            "kind_correct": _share(kind),
            "speed_error_p90_pct": None if not speed.size else 100.0 * _pct(speed, 90),
            "x0_error_p90_m": _pct(x0, 90), "x0_error_max_m": float(x0.max()) if x0.size else None}


def fusion_metrics(many: dict) -> dict:
    """The many-pass part's figures (fusion_study.analyse_pool's results, by pool)."""
    shallow, free = many["shallow"], many["free"]
    found = [s["score"] > shallow["threshold"] for s in shallow["sets"]]
    alarms = [s["score"] > free["threshold"] for s in free["sets"]]
    out = {"shallow_sets": len(found), "shallow_found": int(sum(found)),
           "shallow_found_rate": _share(found),
           "shallow_pool": shallow["pool"], "shallow_refused": len(shallow["refused"]),
           "free_sets": len(alarms), "free_false_alarms": int(sum(alarms)), "free_pool": free["pool"],
           "free_refused": len(free["refused"]),
           "free_max_score": max((s["score"] for s in free["sets"]), default=None)}
    for name in ("growing", "constant"):
        t = many[name]["trend"]
        out[f"{name}_rate_mm_per_day"] = None if t is None else 1e3 * t["rate_m_per_day"]
        out[f"{name}_rate_sigma_mm_per_day"] = None if t is None else 1e3 * t["rate_sigma_m_per_day"]
        out[f"{name}_p_value"] = None if t is None else t["p_value_growth"]
        out[f"{name}_growing"] = None if t is None else bool(t["growing"])
        out[f"{name}_true_rate_mm_per_day"] = 1e3 * many[name]["true_rate_m_per_day"]
        fused = many[name]["fused"]
        out[f"{name}_position_m"] = fused.get("position_m")
    return out
