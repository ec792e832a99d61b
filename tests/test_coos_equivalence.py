"""The compiled COOS cycle (issue 16) plans exactly what today's implementation (``coos_reference.py``) plans.

Recorded inputs (``data/coos_inputs.npz``, written by ``data/make_coos_inputs.py``): 16 ``cease bench coos`` scenes
(seeds 0–15, default planner) and every planning input of the scheduler in the first 3 s of exp2 and exp1 on the
lockstep transport (the cell's planner). Each plan must choose the same states, with the same objective and CPE to
1e-9 and the same candidate and potential counts; the parts (scene, candidates, visibility, smoothness, risk) are
compared too, so a difference is found where it starts.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import coos_reference as ref
import numpy as np
import pytest

from cease_model.candidates import ServoLimits, candidate_targets, servo_follow
from cease_model.coos import Coos, CoosParams, PlanningInput
from cease_model.cpe import collision_criterion, collision_steps, worst_case_criterion, worst_case_steps
from cease_model.rig import RigGeometry
from cease_model.safe_region import PotentialParams, SafeRegionGrid, SafeRegionUpdate, spawn_potentials
from cease_model.sce import SCEs

DATA = Path(__file__).parent / "data" / "coos_inputs.npz"
TOL = {"rtol": 1e-9, "atol": 1e-9}


@cache
def recorded() -> tuple[dict[str, Coos], list[tuple[str, PlanningInput, dict]]]:
    data = np.load(DATA)
    planners, built = {}, {}
    for name, cfg in json.loads(str(data["configs"])).items():
        fields = [{k: np.asarray(v) if isinstance(v, list) else v for k, v in r.items()} for r in cfg["rigs"]]
        rigs = tuple(RigGeometry(**f) for f in fields)
        key = json.dumps([cfg["rigs"], cfg["resolution"], cfg["max_neighbour_angle"]])  # grids are slow to build
        if key not in built:
            built[key] = tuple(
                SafeRegionGrid(r, resolution=res, max_neighbour_angle=ang)
                for r, res, ang in zip(rigs, cfg["resolution"], cfg["max_neighbour_angle"], strict=True)
            )
        grids = built[key]
        params = dict(cfg["params"])
        params["potentials"] = PotentialParams(**params["potentials"])
        params["servo"] = ServoLimits(**params["servo"])
        planners[name] = Coos(rigs, grids, CoosParams(**params))
    cases = []
    for key in sorted({k.split("/")[0] for k in data.files if "/" in k}):
        get = lambda f, key=key: data[f"{key}/{f}"]  # noqa: E731
        sces = SCEs(*(get(f"sces.{f}") for f in ("x", "o", "v", "w", "cov", "u", "radius", "potential")))
        n_rigs = len(get("vision_states"))
        regions = tuple(
            SafeRegionUpdate(get(f"sr{r}.depth"), get(f"sr{r}.reason").astype(int), get(f"sr{r}.source").astype(int))
            for r in range(n_rigs)
        )
        inp = PlanningInput(get("vision_states"), get("arm_caps"), get("tcp"), sces, regions)
        plan = {f: get(f"plan.{f}") for f in ("states", "objective", "cpe", "candidates", "potentials")}
        cases.append((str(get("source")), inp, plan))
    return planners, cases


def reference(coos: Coos) -> ref.ReferenceCoos:
    return ref.ReferenceCoos(coos.rigs, coos.grids, coos.params)


def test_the_recording_covers_both_sources():
    _, cases = recorded()
    sources = [s for s, _, _ in cases]
    assert sources.count("bench") == 16
    assert sources.count("exp2") >= 20 and sources.count("exp1") >= 20
    assert {len(inp.sces) for _, inp, _ in cases} >= {0, 5}  # the start, before anyone is tracked, and after
    assert len({int(p["potentials"]) for _, _, p in cases}) >= 4


@pytest.mark.parametrize("index", range(74))
def test_plans_are_identical_on_recorded_inputs(index):
    planners, cases = recorded()
    source, inp, expected = cases[index]
    coos = planners[source]
    plan = coos.plan(inp)
    old = reference(coos).plan(inp)
    for want in (old, None):  # today's code now, and the plan it made when the inputs were recorded
        states = expected["states"] if want is None else want.states
        objective = float(expected["objective"]) if want is None else want.objective
        cpe = expected["cpe"] if want is None else want.cpe
        count = int(expected["candidates"]) if want is None else want.candidates
        pots = int(expected["potentials"]) if want is None else want.potentials
        np.testing.assert_allclose(plan.states, states, **TOL)
        assert plan.objective == pytest.approx(objective, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(plan.cpe, cpe, **TOL)
        assert (plan.candidates, plan.potentials) == (count, pots)


def _some_cases(step: int = 5):
    planners, cases = recorded()
    return [(planners[s], inp) for s, inp, _ in cases[::step]]


def test_scene_candidates_and_objective_terms_match():
    for coos, inp in _some_cases():
        old = reference(coos)
        scene, scene_ref = coos.scene(inp), old.scene(inp)
        for f in ("x", "l_nominal", "l_worst", "occluded", "lam_x", "lam_v", "p_orient"):
            np.testing.assert_array_equal(getattr(scene, f), getattr(scene_ref, f), err_msg=f)
        for f in ("x", "v", "cov", "u", "radius", "potential"):
            np.testing.assert_array_equal(getattr(scene.sces, f), getattr(scene_ref.sces, f), err_msg=f)
        trajs, trajs_ref = coos.candidates(inp, scene), old.candidates(inp, scene_ref)
        for r, (t, t_ref) in enumerate(zip(trajs, trajs_ref, strict=True)):
            np.testing.assert_array_equal(t, t_ref)
            np.testing.assert_array_equal(coos.visibility(r, t, scene), old.visibility(r, t, scene_ref))
            np.testing.assert_allclose(coos.smoothness(r, t), old.smoothness(r, t), **TOL)
        rng = np.random.default_rng(len(scene.sces))
        observed = rng.random((40, coos.params.steps, len(scene.sces))) < 0.3
        for a, b in zip(coos.risk(observed, scene), old.risk(observed, scene_ref), strict=True):
            np.testing.assert_allclose(a, b, **TOL)


def test_named_functions_match_their_compiled_forms():
    """``collision_criterion``, ``worst_case_criterion``, ``spawn_potentials``, ``servo_follow`` and
    ``candidate_targets`` (what the compiled cycle replaced) against today's versions."""
    for coos, inp in _some_cases(3):
        p = coos.params
        for g, sr in zip(coos.grids, inp.safe_regions, strict=True):
            new, cells = spawn_potentials(g, sr, inp.arm_caps, p.horizon, p.d_max, p.potentials)
            old, cells_ref = ref.spawn_potentials(g, sr, inp.arm_caps, p.horizon, p.d_max, p.potentials)
            np.testing.assert_array_equal(cells, cells_ref)
            for f in ("x", "v", "cov", "u", "radius", "potential"):
                np.testing.assert_array_equal(getattr(new, f), getattr(old, f))
        sces = SCEs.concat(inp.sces, new)
        t = p.dt * np.arange(p.steps + 1)
        path = sces.x[None] + t[:, None, None] * sces.v[None]
        caps = inp.arm_caps[1:]
        swept = collision_criterion(path[1:], sces.radius, caps[:, None], p.margin, x_prev=path[:-1])
        np.testing.assert_array_equal(collision_steps(path, sces.radius, caps, p.margin), swept)
        args = (sces.x[None], sces.v[None], t[1:, None], p.a_max, sces.radius, caps[:, None], p.margin)
        worst = worst_case_criterion(*args, t_prev=t[:-1, None])
        np.testing.assert_array_equal(worst, ref.worst_case_criterion(*args, t_prev=t[:-1, None]))
        np.testing.assert_array_equal(worst_case_steps(sces.x, sces.v, t, p.a_max, sces.radius, caps, p.margin), worst)
        tracks = np.concatenate([inp.tcp[None, 1:], np.swapaxes(path[1:], 0, 1)])
        for r, rig in enumerate(coos.rigs):
            args = (rig, inp.vision_states[r], sces.x, tracks, p.steps)
            targets = candidate_targets(*args)
            np.testing.assert_array_equal(targets, ref.candidate_targets(*args))
            follow = (inp.vision_states[r], targets, p.dt, p.servo, rig.lower, rig.upper)
            np.testing.assert_array_equal(servo_follow(*follow), ref.servo_follow(*follow))


def test_worst_case_steps_at_rest_matches_the_criterion():
    """The branch for SCEs at rest (the recorded ones all move)."""
    planners, cases = recorded()
    coos, inp = planners["bench"], cases[0][1]
    p = coos.params
    rng = np.random.default_rng(3)
    x = rng.uniform([0.2, -0.6, 0.0], [0.9, 0.6, 0.8], (30, 3))
    v = np.where(rng.random((30, 1)) < 0.5, 0.0, rng.normal(0, 0.5, (30, 3)))
    radius = rng.uniform(0.05, 0.2, 30)
    t = p.dt * np.arange(p.steps + 1)
    caps = inp.arm_caps[1:]
    want = worst_case_criterion(x[None], v[None], t[1:, None], p.a_max, radius, caps[:, None], p.margin, t[:-1, None])
    assert want.any() and not want.all()
    np.testing.assert_array_equal(worst_case_steps(x, v, t, p.a_max, radius, caps, p.margin), want)


def test_risk_without_the_prefix_memo_is_the_same():
    """Beyond ``max_steps`` the risk kernel computes every term instead of sharing them by observation prefix."""
    from cease_model.coos_kernels import risk_memo

    for coos, inp in _some_cases(7):
        scene = coos.scene(inp)
        rng = np.random.default_rng(7)
        vis = rng.random((30, coos.params.steps, len(scene.sces))) < 0.5
        other = rng.random((coos.params.steps, len(scene.sces))) < 0.2
        known = int((~scene.sces.potential).sum())
        shared = coos._risk(vis, other, scene, risk_memo(known, coos.params.steps))
        alone = coos._risk(vis, other, scene, risk_memo(known, coos.params.steps, max_steps=0))
        for a, b in zip(shared, alone, strict=True):
            np.testing.assert_array_equal(a, b)


def test_kernels_warm_up():
    from cease_model.compiled import warm_up_coos as warm_up

    warm_up()


def test_potential_parameters_are_checked():
    """Potential SCEs are no longer validated one by one, so their parameters are checked up front."""
    with pytest.raises(ValueError, match="potentials.sigma"):
        PotentialParams(sigma=0.0)
    with pytest.raises(ValueError, match="potentials.radius"):
        PotentialParams(radius=-0.1)
