"""The one run record: its JSON round trip (stages and their histories included), the one
conversion to JSON-ready data, and the record names (hashes) the records written before keep."""

import json
from pathlib import Path

import numpy as np

from shapeopt_hydrogel.study import ConfinementParameters, RunRecord, StageResult
from shapeopt_hydrogel.study.record import jsonable
from shapeopt_hydrogel.study.records import parameter_hash


def _stage(name, force=1e-12):
    return StageResult(name=name, method="newton", converged=True, iterations=3, criterion="gtol",
                       message="converged", energy=-1.25, n_energy=4, n_gradient=4, n_hessian=3,
                       constraint_violation=0.0, seconds=0.5, history=np.array([1.0, 0.5, 0.25]), force=force,
                       force_scale=2.0, gtol=1e-10, active_contacts=7, min_multiplier=None,
                       force_history=np.array([1.0, 1e-6, 1e-12]), violation_history=np.zeros(3),
                       active_history=np.array([0, 5, 7]))


def _through_json(data):
    return json.loads(json.dumps(data, allow_nan=False))


def test_a_record_round_trips_through_json_with_its_stages_and_histories():
    record = RunRecord(V_i=1.0, V_free=3.0, V_conf=2.0, c=50.0,
                       stages={"free": _stage("free"), "confined": _stage("confined", force=float("nan"))},
                       timings={"free": 0.5, "confined": 0.5}, geometry={"confined": {"ok": True}},
                       untouched=["bead 3"], moved_beads={"placed": [[0.0, 0.0, 2.0]], "stiffness": 1.0},
                       closest_distance=np.float64(np.inf), identity={"parameters": {"beads": 1}}, hash="abc",
                       version="0.1.0", grid={"beads": 1}, attempts=2)
    again = RunRecord.from_json(_through_json(record.to_json(histories=True)))
    stage = again.stages["confined"]
    assert np.isnan(stage.force) and np.isnan(stage.relative_force) and stage.min_multiplier is None
    for name in ("history", "force_history", "violation_history", "active_history"):
        np.testing.assert_array_equal(getattr(stage, name), getattr(record.stages["confined"], name))
    assert stage.active_history.dtype.kind == "i"
    assert list(again.stages) == ["free", "confined"]
    assert (again.V_i, again.V_free, again.V_conf, again.c) == (1.0, 3.0, 2.0, 50.0)
    assert again.closest_distance is None  # JSON has no infinity
    assert (again.untouched, again.moved_beads, again.identity) == (record.untouched, record.moved_beads,
                                                                    record.identity)
    assert (again.hash, again.version, again.grid, again.attempts) == ("abc", "0.1.0", {"beads": 1}, 2)
    # without the histories (a summary's, a sweep's record) the stages' scalars still round-trip
    plain = RunRecord.from_json(_through_json(record.to_json()))
    assert plain.stages["free"].energy == -1.25 and plain.stages["free"].history.size == 0
    data = record.to_json()
    assert (data["converged"], data["criterion"], data["iterations"]) == (True, "gtol", 3)
    assert data["solver"]["free"]["relative_force"] == 5e-13


def test_a_failed_record_says_what_failed():
    record = RunRecord.failed(RuntimeError("the solver exploded"), seconds=1.5, worker="host:1")
    data = _through_json(record.to_json())
    assert (data["status"], data["criterion"], data["converged"]) == ("failed", "error", None)
    assert data["error"] == "RuntimeError: the solver exploded" and data["c"] is None
    assert RunRecord.from_json(data) == record


def test_an_earlier_versions_record_is_read():
    earlier = {"hash": "h", "status": "done", "c": 28.0, "V_i": 1.0, "V_free": 3.0, "V_conf": 2.5,
               "converged": True, "criterion": "gtol", "relative_force": 1e-12, "iterations": 3,
               "closest_distance": 2.4, "parameters": {"beads": 5}, "grid": {"beads": 5}, "version": "0.1.0",
               "attempts": 1, "solver": {"confined": {**_stage("confined").to_json(), "force": "nan"}}}
    record = RunRecord.from_json(earlier)
    assert record.converged and record.criterion == "gtol" and np.isnan(record.stages["confined"].force)
    assert record.identity == {"parameters": {"beads": 5}} and record.geometry == {}


def test_one_conversion_to_json_ready_data():
    data = jsonable({"a": np.arange(3), "b": np.float32(0.5), "c": (1, np.int64(2)), "d": Path("x/y"),
                     "e": float("nan"), "f": [np.inf, -np.inf], 3: np.bool_(True)})
    assert data == {"a": [0, 1, 2], "b": 0.5, "c": [1, 2], "d": "x/y", "e": None, "f": [None, None], "3": True}
    assert type(data["c"][1]) is int and type(data["3"]) is bool


def test_the_record_names_of_earlier_sweeps_are_kept():
    # the hash of the default parameters of then (held at the vertices), as the records written before name them
    then = ConfinementParameters(contact="vertices").identity()
    assert parameter_hash(then, version="0.1.0") == "5fd33d58e5902aa0cd85"
    numpy_valued = {**then, "beads": np.int64(20), "bead_radius": np.float64(0.7)}
    assert parameter_hash(numpy_valued, version="0.1.0") == "5fd33d58e5902aa0cd85"
    scene = {"scene": {"gel": {"mesh_size": 0.5}, "beads": {"count": 4, "radius": 0.7}}}
    assert parameter_hash(scene, version="0.1.0") == "628c2d3afc543608f953"


def test_a_stage_stopped_at_round_off_is_labelled_for_what_it_is():
    """A Newton stage that stopped at round-off with its force above gtol is not converged,
    and its label says where it stopped (the run's last line and the table)."""
    from dataclasses import replace

    stopped = replace(_stage("confined", force=1.0096e-10), converged=False, criterion="roundoff", gtol=1e-10,
                      force_scale=1.0)
    assert stopped.outcome() == "NOT CONVERGED (stopped at round-off, above gtol 1.0e-10)"
    assert "NOT CONVERGED (stopped at round-off, above gtol 1.0e-10) (roundoff), force 1.0e-10" in stopped.status()
    assert _stage("confined").outcome() == "converged"
    assert replace(_stage("confined"), converged=False, criterion="maxiter").outcome() == "NOT CONVERGED"
