"""The claims registry on small synthetic row tables: a world where the paper holds, then one change
per claim that breaks it; CLAIMS.md against the registry; the row filter; the tables round trip.

Set PINBAL_CLAIMS_REFERENCE to reproduction folders (os.pathsep between them) to check that the
claims re-evaluated from their tables equal their claims.json and claims.md byte for byte."""
from __future__ import annotations

import copy
import filecmp
import os
import re

import pytest

from pinbal.files import write_json
from pinbal.study.claims import REGISTRY, claims_text, evaluate, results_from_tables, write_claims
from pinbal.study.claims.sweep import Sweep
from pinbal.study.layout import direction_label
from pinbal.study.reproduce import write_tables
from pinbal.study.rows import select_rows

GRID = [2.5 * i for i in range(1, 11)]  # 2.5 ... 25 N s
JOINTS = {"one_link": ["ankle"], "two_link": ["ankle", "hip"], "four_link": ["ankle", "knee", "hip", "shoulder"]}
NEVER = None

# (body, foot, controller, direction): ankle saturates from, falls from, labels ((from push, label), ...)
# the paper's numbers (CLAIMS.md); pushes below the first label are "ankle"
PAPER_WORLD = {
    ("one_link", 1.0, "lqr", 1): (10.0, 17.5, ()),
    ("one_link", 1.0, "ddp", 1): (10.0, 17.5, ()),
    ("one_link", 1.0, "ddp", -1): (10.0, 17.5, ()),
    ("two_link", 1.0, "lqr", 1): (10.0, 20.0, ()),
    ("two_link", 1.0, "ddp", 1): (10.0, NEVER, ((17.5, "hip"),)),
    ("two_link", 1.0, "ddp", -1): (10.0, 12.5, ()),
    ("two_link", 0.5, "lqr", 1): (5.0, 10.0, ()),
    ("two_link", 0.5, "ddp", 1): (5.0, 17.5, ((10.0, "hip"),)),
    ("two_link", 0.5, "ddp", -1): (5.0, 7.5, ()),
    ("four_link", 1.0, "lqr", 1): (12.5, 17.5, ()),
    ("four_link", 1.0, "ddp", 1): (10.0, 25.0, ((15.0, "hip"),)),
    ("four_link", 1.0, "ddp", -1): (10.0, 25.0, ((15.0, "hip"),)),
    ("four_link", 0.5, "lqr", 1): (5.0, 10.0, ()),
    ("four_link", 0.5, "ddp", 1): (5.0, 17.5, ((10.0, "hip"), (15.0, "squat"))),
    ("four_link", 0.5, "ddp", -1): (5.0, 5.0, ()),
}


def make_row(body, foot, controller, push, saturates, falls, labels):
    """A sweep row whose joint extremes grow linearly with the push (0.01 rad per N s)."""
    size, n = abs(push), len(JOINTS[body])
    saturated, fell = saturates is not None and size >= saturates, falls is not None and size >= falls
    return {"body": body, "foot_scale": foot, "controller": controller, "push": push,
            "falls": fell, "ankle_saturated": saturated,
            "strategy": "fall" if fell else next((label for start, label in reversed(labels) if size >= start), "ankle"),
            "joints": JOINTS[body], "q_min": [-0.01 * size] * n, "q_max": [0.01 * size] * n,
            "tau0": [1.0] + [1.0 if size < 20 else -1.0] * (n - 1),
            "tau_peak": [70.0 * foot if saturated else 30.0 * foot] + [size] * (n - 1),
            "first_motion": [1] * n, "stops_reached": [], "stop_impulse": 0.0, "cost": 1.0}


def paper_world() -> list[dict]:
    """One result a task; backward LQR falls at once; the largest balanced backward four-link push
    (22.5) swings the shoulder suddenly and first backward."""
    tasks = sorted({(body, foot, d) for body, foot, _, d in PAPER_WORLD}, key=lambda t: (t[0], -t[1], t[2]))
    results = []
    for body, foot, direction in tasks:
        rows = [make_row(body, foot, c, direction * p, *PAPER_WORLD.get((body, foot, c, direction), (2.5, 2.5, ())))
                for c in ("ddp", "lqr") for p in GRID]
        results.append({"body": body, "foot": foot, "direction": direction, "rows": rows,
                        "log": {"improvements": []}})
    shoulder = row_at(results, "four_link", 1.0, "ddp", -22.5)
    shoulder["q_min"][3], shoulder["first_motion"][3] = -1.0, -1
    return results


def row_at(results, body, foot, controller, push):
    return next(r for r in select_rows(results, body, foot, controller) if r["push"] == push)


def edit(body, foot, controller, direction, change):
    """A break: apply ``change`` to every row of one body, foot, controller and direction."""
    def apply(results):
        for row in select_rows(results, body, foot, controller, direction):
            change(row)
    return apply


def set_from(key, start, value):
    return lambda row: row.update({key: value}) if abs(row["push"]) >= start else None


def every_row(change):
    def apply(results):
        for result in results:
            for row in result["rows"]:
                change(row)
    return apply


BREAKS = {  # claim: a change of the paper world after which the paper's claim does not hold
    "C1": edit("one_link", 1.0, "lqr", 1, lambda r: r.update(ankle_saturated=abs(r["push"]) >= 12.5)),
    "C2": edit("one_link", 1.0, "lqr", 1, lambda r: r.update(falls=abs(r["push"]) >= 20.0)),
    "C3": edit("one_link", 1.0, "ddp", 1, lambda r: r.update(falls=abs(r["push"]) >= 22.5)),
    "C4": edit("one_link", 1.0, "ddp", 1, lambda r: r.update(q_min=[0.0], q_max=[1e-4 * abs(r["push"]) ** 3])),
    "C5": edit("two_link", 1.0, "ddp", 1, set_from("strategy", 12.5, "hip")),
    "C6": edit("two_link", 1.0, "ddp", 1, lambda r: r.update(tau0=[1.0, 1.0])),
    "C7": edit("two_link", 1.0, "ddp", 1, lambda r: r["tau_peak"].__setitem__(0, 60.0)),
    "C8": edit("two_link", 1.0, "ddp", 1, lambda r: r.update(ankle_saturated=abs(r["push"]) >= 12.5)),
    "C9": edit("two_link", 1.0, "ddp", 1, set_from("falls", 22.5, True)),
    "C10": edit("two_link", 1.0, "ddp", -1, lambda r: r.update(falls=False)),
    "C11": edit("two_link", 0.5, "ddp", 1, lambda r: r.update(q_max=[0.05 * abs(r["push"])] * 2)),
    "C12": edit("two_link", 0.5, "lqr", 1, lambda r: r.update(falls=abs(r["push"]) >= 12.5)),
    "C13": edit("four_link", 1.0, "ddp", 1, lambda r: r.update(strategy="ankle")),
    "C14": edit("four_link", 1.0, "ddp", -1, lambda r: r.update(falls=False)),
    "C15": edit("four_link", 1.0, "ddp", -1, lambda r: r["first_motion"].__setitem__(3, 1)),
    "C16": edit("four_link", 1.0, "lqr", 1, lambda r: r.update(ankle_saturated=abs(r["push"]) >= 7.5)),
    "C17": edit("four_link", 0.5, "ddp", -1, lambda r: r.update(falls=abs(r["push"]) >= 17.5)),
    "C18": edit("four_link", 0.5, "ddp", 1, lambda r: r.update(strategy="hip")),
    "C19": edit("four_link", 0.5, "lqr", 1, lambda r: r.update(ankle_saturated=abs(r["push"]) >= 7.5)),
    "C20": every_row(lambda r: r.update(strategy="ankle")),
    "C21": every_row(lambda r: r.update(falls=False)),
}


def by_id(results):
    return {c["id"]: c for c in evaluate(results)}


def test_claims_md_and_registry_name_the_same_claims():
    in_text = set(re.findall(r"^- (C\d+) ", claims_text(), flags=re.MULTILINE))
    assert in_text == set(REGISTRY) == {f"C{i}" for i in range(1, 22)}


def test_every_claim_holds_in_the_paper_world():
    claims = evaluate(paper_world())
    assert [c["id"] for c in claims] == [f"C{i}" for i in range(1, 22)]
    assert {c["id"]: (c["agrees"], c["note"]) for c in claims} == {f"C{i}": (True, "") for i in range(1, 22)}


def test_every_registered_claim_has_a_break():
    assert set(BREAKS) == set(REGISTRY)


@pytest.mark.parametrize("cid", sorted(BREAKS, key=lambda c: int(c[1:])))
def test_each_claim_fails_when_the_paper_does_not_hold(cid):
    results = paper_world()
    BREAKS[cid](results)
    claim = by_id(results)[cid]
    assert claim["agrees"] is False
    assert claim["note"] and claim["measured"] != "not measured"


def test_lqr_thresholds_one_grid_step_off_say_so():
    results = paper_world()
    BREAKS["C1"](results)
    assert by_id(results)["C1"]["measured"] == "LQR saturates at 12.5, falls at 17.5"
    assert by_id(results)["C1"]["note"].startswith("a grid step off")


def test_bodies_and_feet_left_out_are_not_measured():
    results = [r for r in paper_world() if not (r["body"] == "four_link" and r["foot"] == 0.5)]
    claims = by_id(results)
    for cid in ("C17", "C18", "C19"):
        assert claims[cid]["measured"] == "not measured" and not claims[cid]["agrees"]
    assert all(claims[f"C{i}"]["agrees"] for i in range(1, 17))


def test_the_claims_table_marks_a_claim_left_out_not_measured_never_no(tmp_path):
    results = [r for r in paper_world() if not (r["body"] == "four_link" and r["foot"] == 0.5)]
    BREAKS["C5"](results)  # one measured claim that disagrees
    write_claims(tmp_path, results)
    cells = {line.split(" | ")[0].lstrip("| "): line.split(" | ")[3]
             for line in (tmp_path / "claims.md").read_text().splitlines() if re.match(r"\| C\d+ \|", line)}
    assert [cid for cid, agrees in cells.items() if agrees == "not measured"] == ["C17", "C18", "C19"]
    assert cells["C5"] == "no" and cells["C4"] == "yes"


def test_strategy_claims_do_not_read_the_labels_of_falls():
    """The claims judge the strategies of balanced rows: whatever a fallen row is labelled (a
    closed loop that falls is ``fall``), every verdict stays."""
    results = paper_world()
    relabelled = copy.deepcopy(results)
    for result in relabelled:
        for row in result["rows"]:
            if row["falls"]:
                row["strategy"] = "squat"
    assert [c["agrees"] for c in evaluate(relabelled)] == [c["agrees"] for c in evaluate(results)]


def test_a_disagreeing_four_link_claim_without_a_note_names_the_stops():
    results = paper_world()
    BREAKS["C13"](results)  # no transition at all: C13 writes no note of its own
    row_at(results, "four_link", 1.0, "ddp", 25.0).update(stops_reached=["hip"], stop_impulse=1.5)
    assert by_id(results)["C13"]["note"] == "closed loops that reach a joint stop: +25: hip (1.5 N m s)"


def test_a_claim_reads_only_what_it_declares():
    sweep = Sweep(paper_world(), "two_link", (1.0,), ("ddp+",))
    assert [r["push"] for r in sweep.rows("ddp+")] == GRID
    with pytest.raises(KeyError):
        sweep.rows("lqr+")
    with pytest.raises(KeyError):
        sweep.rows("ddp+", foot=0.5)


def test_select_rows_orders_by_size_within_a_direction_and_by_push_over_both():
    results = paper_world()
    backward = select_rows(results, "two_link", 1.0 + 1e-9, "ddp", -1)
    assert [r["push"] for r in backward] == [-p for p in GRID]
    both = select_rows(results, "two_link", 1.0, "ddp")
    assert [r["push"] for r in both] == [-p for p in reversed(GRID)] + GRID
    assert select_rows(results, "two_link", 0.75, "ddp") == []
    assert (direction_label(1), direction_label(-1)) == ("fwd", "bwd")


def write_reproduction_outputs(out, results):
    """What ``reproduce`` writes for the claims: the tables and exchange.json."""
    write_tables(out, results)
    write_json(out / "exchange.json",
               {"improvements": [{"body": r["body"], "foot": r["foot"], **e} for r in results
                                 for e in r["log"]["improvements"]]})


def test_claims_from_the_tables_equal_the_claims_from_the_results(tmp_path):
    results = paper_world()
    BREAKS["C14"](results)
    improvement = {"sweep": 1, "push": -25.0, "neighbour": -22.5, "guess": "policy", "old_cost": 2.0,
                   "new_cost": 1.0, "old_falls": True, "new_falls": False}
    results[next(i for i, r in enumerate(results) if r["body"] == "four_link" and r["direction"] < 0)][
        "log"]["improvements"].append(improvement)
    write_reproduction_outputs(tmp_path, results)
    rebuilt = results_from_tables(tmp_path)
    assert [(r["body"], r["foot"], r["direction"]) for r in rebuilt] == \
        [(r["body"], r["foot"], r["direction"]) for r in results]
    write_claims(tmp_path / "direct", copy.deepcopy(results))
    write_claims(tmp_path / "rebuilt", rebuilt)
    for name in ("claims.json", "claims.md"):
        assert (tmp_path / "rebuilt" / name).read_bytes() == (tmp_path / "direct" / name).read_bytes()
    assert "| four_link | 1 | -25 | -22.5 | policy |" in (tmp_path / "rebuilt" / "claims.md").read_text()


REFERENCES = [p for p in os.environ.get("PINBAL_CLAIMS_REFERENCE", "").split(os.pathsep) if p]


@pytest.mark.skipif(not REFERENCES, reason="PINBAL_CLAIMS_REFERENCE names no reproduction folder")
@pytest.mark.parametrize("reference", REFERENCES)
def test_claims_of_a_reference_reproduction_are_unchanged(reference, tmp_path):
    write_claims(tmp_path, results_from_tables(reference))
    for name in ("claims.json", "claims.md"):
        assert filecmp.cmp(tmp_path / name, os.path.join(reference, name), shallow=False), name
