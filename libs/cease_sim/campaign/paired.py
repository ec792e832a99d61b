"""One policy against each other on the same scenes: paired differences with 95 % intervals.

Every policy of a campaign runs the same scenes, so "fewer contacts than each baseline" is a paired question: per
scene the difference of moving contacts, productivity and visible coverage, with a percentile bootstrap over the
scenes (both policies' figures resampled together), and an exact two-sided sign test (McNemar's) on the scenes that
one policy touched with the arm moving and the other did not. Pairing removes the scene-to-scene spread that the
per-policy intervals carry, which is most of it: the same hard scenes are hard for every policy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import stats

from .stats import bootstrap
from .track_truth import GUARDS

Row = dict[str, Any]
EVENT_LABELS = (  # events counted per run: (count, seconds, label)
    ("near_misses_moving", "near_moving_s", "near misses (< 5 cm) moving"),
    ("ssm_violations", "ssm_violation_s", "SSM violations (truth)"),
)


def sign_test(only_a: int, only_b: int) -> float:
    """Exact two-sided p-value of McNemar's test: ``only_a`` scenes touched by A alone, ``only_b`` by B alone; under
    "neither is safer" each of them is A's with probability ½."""
    n = only_a + only_b
    return 1.0 if n == 0 else float(stats.binomtest(only_a, n, 0.5).pvalue)


def _by_seed(table: list[Row], policy: str) -> dict[int, Row]:
    return {int(r["seed"]): r for r in table if r["policy"] == policy}


def _ratio_gap(seg_a: np.ndarray, seg_b: np.ndarray, ref: np.ndarray) -> float:
    total = ref.sum()
    return float((seg_a.sum() - seg_b.sum()) / total) if total else float("nan")


def _rounded(value: float, ci: tuple[float, float]) -> dict[str, Any]:
    return {"diff": round(value, 4), "ci95": [round(ci[0], 4), round(ci[1], 4)]}


def paired(table: list[Row], a: str, b: str) -> dict[str, Any]:
    """``a`` − ``b`` over the scenes both ran (rows as :func:`cease_sim.campaign.report.rows` gives them)."""
    rows_a, rows_b = _by_seed(table, a), _by_seed(table, b)
    seeds = sorted(set(rows_a) & set(rows_b))
    if not seeds:
        raise ValueError(f"policies: {a} and {b} share no scene")
    pa, pb = [rows_a[s] for s in seeds], [rows_b[s] for s in seeds]

    def col(rows: list[Row], key: str) -> np.ndarray:
        return np.array([float(r[key]) for r in rows])

    moving_a, moving_b = col(pa, "contacts_moving"), col(pb, "contacts_moving")
    contacts = moving_a - moving_b
    only_a, only_b = alone(moving_a, moving_b)
    seg_a, seg_b, ref = col(pa, "segments"), col(pb, "segments"), col(pa, "reference_segments")
    coverage = col(pa, "coverage_avg") - col(pb, "coverage_avg")
    families: dict[str, Any] = {}
    for family in sorted({r["family"] for r in pa}):
        gap = coverage[np.array([r["family"] == family for r in pa])]
        families[family] = {"scenes": len(gap), **_rounded(gap.mean(), bootstrap((gap,), np.mean))}
    return {
        "scenes": len(seeds),
        "contacts_moving": [int(moving_a.sum()), int(moving_b.sum())],
        "contacts_moving_per_scene": _rounded(contacts.mean(), bootstrap((contacts,), np.mean)),
        "scenes_touched_alone": [only_a, only_b],
        "sign_test_p": round(sign_test(only_a, only_b), 4),
        "productivity": _rounded(_ratio_gap(seg_a, seg_b, ref), bootstrap((seg_a, seg_b, ref), _ratio_gap)),
        "coverage_avg": _rounded(coverage.mean(), bootstrap((coverage,), np.mean)),
        "coverage_avg_by_family": families,
        **{k: v for count, seconds, _ in EVENT_LABELS for k, v in events(pa, pb, count, seconds).items()},
        **{k: v for prefix, _, _ in GUARDS for k, v in near_guard(pa, pb, prefix).items()},
    }


def _share(unguarded: np.ndarray, parts: np.ndarray) -> float:
    return float(unguarded.sum() / parts.sum()) if parts.sum() else float("nan")


def _share_gap(unguarded_a: np.ndarray, parts_a: np.ndarray, unguarded_b: np.ndarray, parts_b: np.ndarray) -> float:
    return _share(unguarded_a, parts_a) - _share(unguarded_b, parts_b)


def near_guard(pa: list[Row], pb: list[Row], prefix: str = "near") -> dict[str, Any]:
    """The share of the near parts' instants with no track near them (:mod:`.track_truth`; ``prefix`` ``near_hand``:
    the hands'), each policy's over the scenes both ran (its instants pooled), and their difference with the scenes
    resampled together — a resample in which a policy has no near part gives no difference and is left out of the
    interval. None when some row is from before the guard was measured (e.g. pooled with an older campaign) or a
    policy had no part near the arm."""
    keys = (f"{prefix}_unguarded", f"{prefix}_parts")
    if any(r.get(k) in (None, "") for r in pa + pb for k in keys):
        return {}
    cols = tuple(np.array([float(r[k]) for r in rows]) for rows in (pa, pb) for k in keys)
    if not cols[1].sum() or not cols[3].sum():
        return {}
    shares = [round(_share(*cols[:2]), 4), round(_share(*cols[2:]), 4)]
    gap = _rounded(_share_gap(*cols), bootstrap(cols, _share_gap))
    return {f"{prefix}_unguarded": shares, f"{prefix}_unguarded_gap": gap}


def alone(a: np.ndarray, b: np.ndarray) -> tuple[int, int]:
    """The scenes where only ``a`` (then only ``b``) counted an event."""
    return int(np.sum((a > 0) & (b == 0))), int(np.sum((b > 0) & (a == 0)))


def events(pa: list[Row], pb: list[Row], count: str, seconds: str) -> dict[str, Any]:
    """Events counted per run (near misses, SSM violations) paired like the contacts, and their seconds per scene
    (none when some row was measured before they were, e.g. pooled with an older campaign)."""
    if any(r.get(seconds) in (None, "") for r in pa + pb):
        return {}
    n_a, n_b = (np.array([float(r[count]) for r in rows]) for rows in (pa, pb))
    gap = np.array([float(a[seconds]) - float(b[seconds]) for a, b in zip(pa, pb, strict=True)])
    only_a, only_b = alone(n_a, n_b)
    return {
        count: [int(n_a.sum()), int(n_b.sum())],
        f"{count}_scenes_alone": [only_a, only_b],
        f"{count}_sign_test_p": round(sign_test(only_a, only_b), 4),
        f"{seconds}_per_scene": _rounded(gap.mean(), bootstrap((gap,), np.mean)),
    }


def comparisons(table: list[Row], policy: str = "cease") -> dict[str, dict[str, Any]]:
    """``policy`` against every other policy of ``table`` (none when it is absent or alone)."""
    names = list(dict.fromkeys(r["policy"] for r in table))
    if policy not in names:
        return {}
    return {other: paired(table, policy, other) for other in names if other != policy}


def interval(d: dict[str, Any], digits: int = 3, scale: float = 1.0) -> str:
    """A paired difference and its interval as text, times ``scale`` (100: in points): ``+0.012 [+0.001, +0.024]``."""
    diff, (low, high) = (scale * d["diff"], [scale * x for x in d["ci95"]])
    return f"{diff:+.{digits}f} [{low:+.{digits}f}, {high:+.{digits}f}]"


def text(comparisons_: dict[str, dict[str, Any]], policy: str = "cease") -> str:
    """The paired differences as lines of text, one per baseline."""
    f = interval
    lines = [f"{policy} − baseline, paired on the same scenes (95 % bootstrap intervals):"]
    for other, c in comparisons_.items():
        worst = min(c["coverage_avg_by_family"].items(), key=lambda kv: kv[1]["diff"])
        lines.append(
            f"  vs {other:7s} moving contacts {c['contacts_moving'][0]} vs {c['contacts_moving'][1]}, per scene "
            f"{f(c['contacts_moving_per_scene'])}; scenes touched alone {c['scenes_touched_alone'][0]} vs "
            f"{c['scenes_touched_alone'][1]} (sign test p {c['sign_test_p']:.3f}); productivity "
            f"{f(c['productivity'])}; coverage {f(c['coverage_avg'])}, worst family {worst[0]} {f(worst[1])}"
        )
        for count, seconds, label in EVENT_LABELS:
            if count in c:
                lines.append(
                    f"             {label} {c[count][0]} vs {c[count][1]}, scenes alone {c[f'{count}_scenes_alone'][0]}"
                    f" vs {c[f'{count}_scenes_alone'][1]} (sign test p {c[f'{count}_sign_test_p']:.3f}); s per scene "
                    f"{f(c[f'{seconds}_per_scene'])}"
                )
        for prefix, _, what in GUARDS:
            if f"{prefix}_unguarded" in c:
                (a, b), gap = c[f"{prefix}_unguarded"], f(c[f"{prefix}_unguarded_gap"], 1, 100)
                lines.append(f"             {what} unguarded {100 * a:.1f} % vs {100 * b:.1f} %, {gap} points")
    return "\n".join(lines)


def pooled(campaigns: list[tuple[str, dict[str, Any], list[Row]]], ignore: tuple[str, ...] = ()) -> list[Row]:
    """The rows of several campaigns (``(name, campaign.json, runs.csv rows)``) as one table, refused when they
    overlap in scenes, mix training and evaluation seeds, or ran different cells or scene lengths (the field named;
    ``ignore``: the cell's dotted fields, e.g. ``ssm.own_sigma``, whose difference the caller knows changes nothing)."""
    first_name, first, _ = campaigns[0]
    seen: dict[int, str] = {}
    out: list[Row] = []
    for name, info, table in campaigns:
        for key in ("split", "duration_s", "cell"):
            for field in _differences(info.get(key), first.get(key), key):
                if key != "cell" or field.removeprefix("cell.") not in ignore:
                    values = f"{_at(info, field)!r:.80} vs {_at(first, field)!r:.80}"
                    raise ValueError(f"{field}: {name} differs from {first_name} ({values})")
        for seed in {int(r["seed"]) for r in table}:
            if seed in seen:
                raise ValueError(f"seed: scene {seed} is in both {seen[seed]} and {name}")
            seen[seed] = name
        out.extend(table)
    return out


def _differences(a: Any, b: Any, path: str) -> list[str]:
    """The dotted paths below ``path`` where ``a`` and ``b`` differ (a key only one of them has included)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [f for k in sorted(set(a) | set(b)) for f in _differences(a.get(k), b.get(k), f"{path}.{k}")]
    return [] if a == b else [path]


def _at(info: dict[str, Any], field: str) -> Any:
    for key in field.split("."):
        info = info.get(key) if isinstance(info, dict) else None
    return info
