"""``studies.roles``: table distances, places in the formation, the together/apart/copies
groups, and the claims judged on them."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from shapeform.policy import Policy, softmax, task_metadata
from shapeform.studies import roles
from shapeform.studies.claims import FAILS, HOLDS, PARTLY, UNMEASURED
from shapeform.studies.claims_text import role_claims
from shapeform.task import N_ACTIONS, N_OBS, make_task
from shapeform.world import load_shape, load_world


def test_table_distance_is_the_visit_weighted_total_variation():
    p = np.array([[1.0, 0.0], [0.5, 0.5]])
    q = np.array([[0.0, 1.0], [0.5, 0.5]])
    assert roles.table_distance(p, p, np.array([3.0, 1.0])) == 0.0
    assert roles.table_distance(p, q, np.array([1.0, 0.0])) == 1.0
    assert roles.table_distance(p, q, np.array([1.0, 3.0])) == pytest.approx(0.25)
    assert roles.table_distance(p, q, np.zeros(2)) == 0.0


def test_places_rank_each_agents_cell_in_row_then_column_order():
    cells = np.array([[[1, 1], [0, 0], [1, 0], [0, 1]],      # agent 0 bottom right ...
                      [[0, 0], [0, 1], [1, 0], [1, 1]]])
    assert roles.places(cells).tolist() == [[3, 0, 2, 1], [0, 1, 2, 3]]


def test_a_fixed_role_and_none_are_told_apart():
    square = [[0, 0], [0, 1], [1, 0], [1, 1]]
    rng = np.random.default_rng(0)
    fixed = np.array([square] * 200)                         # agent i always in place i
    mixed = np.array([[square[k] for k in rng.permutation(4)] for _ in range(400)])
    a, b = roles.place_table(fixed, 4), roles.place_table(mixed, 4)
    assert a["max_share"] == 1.0 and a["chi2_p"] < 1e-10 and a["formations"] == 200
    assert b["max_share"] < 0.35 and b["chi2_p"] > 0.001
    assert np.array(b["table"]).sum(axis=1).tolist() == [400] * 4
    empty = roles.place_table(np.zeros((0, 4, 2), dtype=np.int64), 4)
    assert empty["formations"] == 0 and np.isnan(empty["max_share"])


def _line2(theta_seed: int) -> Policy:
    task = make_task(load_world("5x5"), load_shape("line2"))
    rng = np.random.default_rng(theta_seed)
    theta = rng.normal(0, 0.5, (2, N_OBS, N_ACTIONS))
    return Policy(theta=theta, method="gpomdp", **task_metadata(task))


def test_compositions_take_agents_from_the_groups_of_one_corner():
    a, b, c = _line2(1), _line2(2), _line2(3)
    members = [roles.Member(0, "bl", a), roles.Member(1, "bl", b), roles.Member(2, "tr", c)]
    rows = roles.compositions(members, 30, 5, 10_000)
    assert [r["corner"] for r in rows] == ["bl"] * 5        # tr has one group: none made
    assert [r["kind"] for r in rows] == ["together", "together", "apart", "copies", "copies"]
    assert rows[2]["groups"] == [0, 1] and rows[3]["groups"] == [0, 0]
    assert all(r["mean"] > 0 and r["censored"] == 0 for r in rows)
    sim = roles.similarity(members)
    assert sim["together_pairs"] == 3 and sim["apart_same_pairs"] == 4
    assert sim["apart_other_pairs"] == 8
    shared = replace(a, theta=np.repeat(a.theta[:1], 2, axis=0))    # one table, twice
    same = roles.similarity([roles.Member(0, "bl", shared), roles.Member(1, "bl", shared)])
    assert same["apart_same"] == 0.0 == same["together"] and np.isnan(same["apart_other"])
    probs, visits = roles.visit_counts(a, 0, 200, 8)
    assert np.allclose(probs, softmax(a.theta)) and visits.sum() == 2 * 200 * 8


def _data(apart=10.0, copies=10.0, same=0.2, other=0.6, share=0.3):
    return {"similarity": {"together": 0.1, "apart_same": same, "apart_other": other},
            "compositions": [
                {"corner": "bl", "kind": "together", "groups": [0] * 4, "mean": 10.0,
                 "median": 9.0, "censored": 0},
                {"corner": "bl", "kind": "apart", "groups": [0, 1, 0, 1], "mean": apart,
                 "median": 9.0, "censored": 0},
                {"corner": "bl", "kind": "copies", "groups": [0] * 4, "mean": copies,
                 "median": 9.0, "censored": 0}],
            "roles": [{"group": g, "max_share": share if g else 0.3, "chi2_p": 0.5,
                       "formations": 100} for g in range(3)],
            "agents": 4}


def test_the_role_claims_follow_from_the_numbers():
    def verdicts(**k):
        return [c.verdict for c in role_claims("paper", _data(**k), "cmd")]

    assert verdicts() == [HOLDS, HOLDS]
    assert verdicts(apart=25.0) == [PARTLY, HOLDS]           # apart 2.5x the together mean
    assert verdicts(apart=25.0, same=0.7) == [FAILS, HOLDS]  # and same corner no closer
    assert verdicts(share=0.9) == [HOLDS, FAILS]             # two of three groups hold roles
    data = _data()
    data["roles"][1]["max_share"] = 0.9
    assert [c.verdict for c in role_claims("paper", data, "cmd")][1] == PARTLY
    none = {**_data(), "compositions": [], "roles": []}
    assert [c.verdict for c in role_claims("paper", none, "cmd")] == [UNMEASURED, UNMEASURED]
