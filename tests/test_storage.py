"""Result files: exact round trips, the SPEC layout, atomic writes and clear read errors."""

from __future__ import annotations

import dataclasses
import math
import re
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from motionuq import RESULT_FORMAT_VERSION, __version__
from motionuq.errors import ResultFileError
from motionuq.output import hdf5, report
from motionuq.records import GpcRecord, ParetoPoint, ParetoRecord, PlanRecord

YAML = "name: test-arm\njoints: 2\n"


def random_plan(
    rng: np.random.Generator,
    *,
    n_t: int = 11,
    n: int = 2,
    n_ctrl: int = 6,
    n_b: int = 4,
    n_cp: int = 12,
    n_p: int = 1,
    n_obs: int = 1,
    degree: int = 3,
    status: str = "converged",
) -> PlanRecord:
    """A PlanRecord of random arrays with the shapes of `motionuq.records`."""
    n_states = 2 * n

    def r(*shape: int) -> np.ndarray:
        return rng.standard_normal(shape)

    effort, variance = float(rng.uniform(1, 10)), float(rng.uniform(0, 1e-3))
    return PlanRecord(
        problem_yaml=YAML,
        status=status,
        message="Optimization terminated successfully",
        control_points=r(n_ctrl, n),
        knots=np.sort(rng.uniform(0, 2, n_ctrl + degree + 1)),
        degree=degree,
        time=np.linspace(0.0, 2.0, n_t),
        torque=r(n_t, n),
        q_mean=r(n_t, n),
        q_std=np.abs(r(n_t, n)),
        qd_mean=r(n_t, n),
        qd_std=np.abs(r(n_t, n)),
        tip_mean=r(n_t, 2),
        tip_std=np.abs(r(n_t, 2)),
        terminal_error_mean=r(2),
        terminal_error_std=np.abs(r(2)),
        wall_mean=r(n_t, n),
        wall_std=np.abs(r(n_t, n)),
        obstacle_mean=r(n_t, n, n_obs),
        obstacle_std=np.abs(r(n_t, n, n_obs)),
        gpc=GpcRecord(
            multi_indices=rng.integers(0, 4, (n_b, n_p)),
            nodes=r(n_cp, n_p),
            weights=rng.uniform(0, 1, n_cp),
            coefficients=r(n_b, n_t, n_states),
            loo_error=np.abs(r(n_t, n_states)),
            paths=tuple(f"links[{i}].mass" for i in range(n_p)),
            distributions=("uniform",) * n_p,
            condition_number=float(rng.uniform(1, 100)),
        ),
        objective={"total": effort + variance, "effort": effort, "terminal_variance": variance},
        constraints={"max_violation": float(rng.uniform(-1, 0))},
        timing={
            "wall_seconds": float(rng.uniform(0, 100)),
            "function_evaluations": int(rng.integers(1, 500)),
            "gradient_evaluations": int(rng.integers(1, 100)),
            "iterations": int(rng.integers(1, 100)),
        },
        attrs={"seed": int(rng.integers(0, 2**31)), "problem_sha256": "ab" * 32},
        created="2024-05-01T12:00:00Z",
    )


def _assert_same(actual: Any, expected: Any, where: str = "record") -> None:
    """Exact equality, recursing into dataclasses, dicts and sequences; NaN equals NaN."""
    if dataclasses.is_dataclass(expected):
        assert type(actual) is type(expected), where
        for f in dataclasses.fields(expected):
            _assert_same(getattr(actual, f.name), getattr(expected, f.name), f"{where}.{f.name}")
    elif isinstance(expected, np.ndarray):
        assert isinstance(actual, np.ndarray), f"{where}: {type(actual)}"
        assert actual.dtype == expected.dtype, f"{where}: {actual.dtype} != {expected.dtype}"
        assert actual.shape == expected.shape, f"{where}: {actual.shape} != {expected.shape}"
        # identity: an HDF5 round trip (or a copy) returns the stored bits.
        np.testing.assert_array_equal(actual, expected, err_msg=where)  # identity, above
    elif isinstance(expected, dict):
        assert isinstance(actual, dict), f"{where}: {type(actual)}"
        assert set(actual) == set(expected), f"{where}: keys"
        for key in expected:
            _assert_same(actual[key], expected[key], f"{where}[{key!r}]")
    elif isinstance(expected, (list, tuple)):
        assert type(actual) is type(expected), f"{where}: {type(actual)}"
        assert len(actual) == len(expected), where
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            _assert_same(a, e, f"{where}[{i}]")
    elif isinstance(expected, float) and math.isnan(expected):
        assert isinstance(actual, float) and math.isnan(actual), f"{where}: {actual!r}"
    else:
        assert type(actual) is type(expected), f"{where}: {type(actual)} != {type(expected)}"
        # identity: an HDF5 round trip of a scalar.
        assert actual == expected, f"{where}: {actual!r} != {expected!r}"


def _folder_names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# --------------------------------------------------------------------------- plan files


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_plan_round_trip_is_exact(tmp_path: Path, seed: int) -> None:
    plan = random_plan(np.random.default_rng(seed))
    out = hdf5.write_plan(tmp_path / "plan.h5", plan)
    assert out == tmp_path / "plan.h5"
    _assert_same(hdf5.read_plan(out), plan)
    _assert_same(hdf5.read_any(out), plan)
    assert _folder_names(tmp_path) == ["plan.h5"]


def test_attribute_order_is_kept(tmp_path: Path) -> None:
    # `show` lists objective terms in the order the solver reported them.
    plan = random_plan(np.random.default_rng(30))
    plan.objective = {"total": 1.0, "zeta": 2.0, "alpha": 3.0, "effort": 4.0}
    plan.attrs = {f"k{9 - i}": i for i in range(10)}
    back = hdf5.read_plan(hdf5.write_plan(tmp_path / "plan.h5", plan))
    assert list(back.objective) == list(plan.objective)
    assert list(back.attrs) == list(plan.attrs)


def test_plan_file_has_the_spec_layout(tmp_path: Path) -> None:
    plan = random_plan(np.random.default_rng(3))
    path = hdf5.write_plan(tmp_path / "plan.h5", plan)
    with h5py.File(path, "r") as h5:
        assert h5.attrs["format_version"] == RESULT_FORMAT_VERSION
        assert h5.attrs["motionuq_version"] == __version__
        assert h5.attrs["kind"] == "plan"
        assert h5.attrs["problem_yaml"] == YAML
        assert h5.attrs["status"] == "converged"
        assert h5.attrs["seed"] == plan.attrs["seed"]
        assert h5["solution/control_points"].shape == (6, 2)
        assert h5["solution/knots"].shape == (6 + 3 + 1,)
        assert h5["solution"].attrs["degree"] == 3
        assert h5["time"].shape == (11,)
        assert h5["torque"].shape == (11, 2)
        for name in ("q_mean", "q_std", "qd_mean", "qd_std", "wall_mean", "wall_std"):
            assert h5[f"stats/{name}"].shape == (11, 2)
        assert h5["stats/tip_std"].shape == (11, 2)
        assert h5["stats/terminal_error_std"].shape == (2,)
        assert h5["stats/obstacle_mean"].shape == (11, 2, 1)
        assert h5["gpc/multi_indices"].shape == (4, 1)
        assert h5["gpc/nodes"].shape == (12, 1)
        assert h5["gpc/weights"].shape == (12,)
        assert h5["gpc/coefficients"].shape == (4, 11, 4)
        assert h5["gpc/loo_error"].shape == (11, 4)
        assert list(h5["gpc"].attrs["paths"]) == ["links[0].mass"]
        # identity: HDF5 round trips of the written scalars.
        assert h5["objective"].attrs["effort"] == plan.objective["effort"]
        assert h5["constraints"].attrs["max_violation"] == plan.constraints["max_violation"]
        assert h5["timing"].attrs["iterations"] == plan.timing["iterations"]


def test_created_is_set_at_write_when_empty(tmp_path: Path) -> None:
    plan = dataclasses.replace(random_plan(np.random.default_rng(4)), created="")
    before = datetime.now(UTC).replace(microsecond=0)
    back = hdf5.read_plan(hdf5.write_plan(tmp_path / "plan.h5", plan))
    assert plan.created == ""  # the record given is not changed
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", back.created)
    created = datetime.fromisoformat(back.created)
    assert created.utcoffset() is not None and created.utcoffset().total_seconds() == 0
    assert before <= created <= datetime.now(UTC)


def test_root_attrs_of_every_kind_round_trip(tmp_path: Path) -> None:
    attrs = {
        "text": "héllo",
        "integer": 7,
        "real": 0.1,
        "flag": True,
        "off": False,
        "nan": math.nan,
        "inf": -math.inf,
        "numpy_scalar": np.float64(2.5),
        "names": ["a", "bb", "ccc"],
        "numbers": [1.0, 2.5, math.nan],
        "counts": [1, 2, 3],
        "flags": [True, False],
        "mixed": [1, 2.5, "x"],
        "empty": [],
        "nothing": None,
        "settings": {"rtol": 1e-8, "method": "SLSQP", "nested": {"k": [1, 2]}},
        "looks_like_json": "json:[1, 2]",
        "names_like_json": ["json:x", "y"],
    }
    plan = dataclasses.replace(random_plan(np.random.default_rng(5)), attrs=attrs)
    back = hdf5.read_plan(hdf5.write_plan(tmp_path / "plan.h5", plan))
    expected = dict(attrs, numpy_scalar=2.5)
    _assert_same(back.attrs, expected)
    # Tuples are stored like lists and come back as lists.
    plan = dataclasses.replace(plan, attrs={"pair": (1.0, 2.0), "words": ("x", "y")})
    back = hdf5.read_plan(hdf5.write_plan(tmp_path / "plan.h5", plan))
    _assert_same(back.attrs, {"pair": [1.0, 2.0], "words": ["x", "y"]})
    with h5py.File(tmp_path / "plan.h5", "r") as h5:  # native attrs, not JSON text
        assert h5.attrs["pair"].dtype == np.float64


def test_sections_with_nested_dicts_and_arrays_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(6)
    sections = {
        "monte_carlo": {
            "samples": 1000,
            "seed": 12,
            "mean_error": rng.standard_normal((11, 4)),
            "tiny": np.array([1.0, 2.0]),  # any ndarray is a dataset, however small
            "scalar": np.array(3.5),
            "indices": np.arange(5, dtype=np.int32),
            "hit": np.array([True, False, True]),
            "labels": np.array(["q1", "q2", "tip"]),
            "empty": np.zeros((11, 2, 0)),
            "edges": [0.5, 1.5],
        },
        "certify": {
            "violation_share": 0.0,
            "worst": {"constraint": "wall", "value": -0.01, "where": {"t": 1.2, "xi": [0.3]}},
            "grid": {"time": np.linspace(0, 2, 101)},
        },
        "sobol": {},
    }
    plan = dataclasses.replace(random_plan(rng), sections=sections)
    path = hdf5.write_plan(tmp_path / "plan.h5", plan)
    back = hdf5.read_plan(path)
    _assert_same(back, plan)
    with h5py.File(path, "r") as h5:
        mc = h5["monte_carlo"]
        assert isinstance(mc["tiny"], h5py.Dataset) and isinstance(mc["scalar"], h5py.Dataset)
        assert "samples" in mc.attrs and "edges" in mc.attrs
        assert isinstance(h5["certify/worst/where"], h5py.Group)
        assert isinstance(h5["certify/grid/time"], h5py.Dataset)


def test_nan_and_inf_values_round_trip(tmp_path: Path) -> None:
    plan = random_plan(np.random.default_rng(7), status="failed")
    plan.q_mean[3, 1] = np.nan
    plan.tip_std[0, :] = np.inf
    plan.gpc.coefficients[1, 2, 3] = -np.inf
    plan.objective["terminal_variance"] = math.nan
    plan.constraints["max_violation"] = math.inf
    plan.gpc.condition_number = math.inf
    back = hdf5.read_plan(hdf5.write_plan(tmp_path / "plan.h5", plan))
    _assert_same(back, plan)


def test_deterministic_plan_without_obstacles_round_trips(tmp_path: Path) -> None:
    # Deterministic records: n_b = n_cp = 1, n_p = 0; no obstacles gives (n_t, n, 0).
    plan = random_plan(np.random.default_rng(8), n_b=1, n_cp=1, n_p=0, n_obs=0)
    assert plan.obstacle_mean.shape == (11, 2, 0) and plan.gpc.paths == ()
    back = hdf5.read_plan(hdf5.write_plan(tmp_path / "plan.h5", plan))
    _assert_same(back, plan)


def test_bad_names_are_refused(tmp_path: Path) -> None:
    plan = random_plan(np.random.default_rng(9))
    with pytest.raises(ValueError, match=r"\['status'\] are set by the result layout"):
        hdf5.write_plan(tmp_path / "a.h5", dataclasses.replace(plan, attrs={"status": "x"}))
    with pytest.raises(ValueError, match="'stats' is a group of the result layout"):
        hdf5.write_plan(tmp_path / "a.h5", dataclasses.replace(plan, sections={"stats": {}}))
    with pytest.raises(ValueError, match="invalid name 'a/b'"):
        hdf5.write_plan(tmp_path / "a.h5", dataclasses.replace(plan, sections={"a/b": {}}))
    with pytest.raises(TypeError, match=r"attrs\.array: numpy arrays are stored only in sections"):
        hdf5.write_plan(
            tmp_path / "a.h5", dataclasses.replace(plan, attrs={"array": np.ones(2)})
        )
    assert _folder_names(tmp_path) == []


# --------------------------------------------------------------------------- atomic writes


def test_write_goes_through_a_temporary_file_in_the_same_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    renames: list[tuple[Path, Path]] = []
    real_replace = hdf5.os.replace

    def spy(src: str, dst: str) -> None:
        renames.append((Path(src), Path(dst)))
        assert Path(src).is_file() and h5py.is_hdf5(src)
        real_replace(src, dst)

    monkeypatch.setattr(hdf5.os, "replace", spy)
    hdf5.write_plan(tmp_path / "plan.h5", random_plan(np.random.default_rng(10)))
    [(src, dst)] = renames
    assert dst == tmp_path / "plan.h5" and src.parent == tmp_path
    assert re.fullmatch(r"\.plan\.h5\.tmp-\d+-[0-9a-f]+", src.name)


@pytest.mark.parametrize(
    ("change", "error"),
    [
        ({"attrs": {"bad": object()}}, r"attrs\.bad: cannot store value of type object"),
        ({"sections": {"s": {"objects": np.array([object()])}}}, "Object dtype"),
        ({"objective": {"total": {1, 2}}}, "objective.total: cannot store value of type set"),
    ],
)
def test_failed_write_keeps_the_earlier_file_and_leaves_no_temp_file(
    tmp_path: Path, change: dict[str, Any], error: str
) -> None:
    rng = np.random.default_rng(11)
    good = random_plan(rng)
    path = hdf5.write_plan(tmp_path / "plan.h5", good)
    bad = dataclasses.replace(random_plan(rng), **change)
    with pytest.raises(TypeError, match=error):
        hdf5.write_plan(path, bad)
    assert _folder_names(tmp_path) == ["plan.h5"]
    _assert_same(hdf5.read_plan(path), good)


def test_update_sections_adds_and_replaces_and_keeps_everything_else(tmp_path: Path) -> None:
    rng = np.random.default_rng(12)
    plan = dataclasses.replace(
        random_plan(rng),
        attrs={"names": ["a", "b"], "settings": {"x": 1}, "flags": [True], "pi": 3.14},
        sections={"monte_carlo": {"samples": 10, "err": rng.standard_normal(30)}, "old": {"a": 1}},
    )
    path = hdf5.write_plan(tmp_path / "plan.h5", plan)
    certify = {"samples": 4096, "violation_share": 0.0, "worst": {"value": -1e-3}}
    hdf5.update_sections(path, {"certify": certify, "old": {"b": np.arange(3)}})
    expected = dataclasses.replace(
        plan, sections={**plan.sections, "old": {"b": np.arange(3)}, "certify": certify}
    )
    back = hdf5.read_plan(path)
    assert set(back.sections) == {"monte_carlo", "old", "certify"}
    _assert_same(back.sections["old"], expected.sections["old"])
    _assert_same(back.sections["certify"], certify)
    _assert_same(dataclasses.replace(back, sections={}), dataclasses.replace(plan, sections={}))
    _assert_same(back.sections["monte_carlo"], plan.sections["monte_carlo"])
    with h5py.File(path, "r") as h5:
        assert h5.attrs["format_version"] == RESULT_FORMAT_VERSION and h5.attrs["kind"] == "plan"
    assert _folder_names(tmp_path) == ["plan.h5"]


def test_failed_update_sections_keeps_the_file(tmp_path: Path) -> None:
    plan = random_plan(np.random.default_rng(13))
    path = hdf5.write_plan(tmp_path / "plan.h5", plan)
    with pytest.raises(TypeError, match=r"sections\.certify\.bad"):
        hdf5.update_sections(path, {"certify": {"ok": 1, "bad": object()}})
    _assert_same(hdf5.read_plan(path), plan)
    assert _folder_names(tmp_path) == ["plan.h5"]
    with pytest.raises(ResultFileError, match=r"missing\.h5: no such result file"):
        hdf5.update_sections(tmp_path / "missing.h5", {"certify": {}})


# --------------------------------------------------------------------------- read errors


def test_missing_file_is_a_result_file_error(tmp_path: Path) -> None:
    with pytest.raises(ResultFileError, match=r"nothing\.h5: no such result file"):
        hdf5.read_plan(tmp_path / "nothing.h5")


def test_not_hdf5_is_a_result_file_error(tmp_path: Path) -> None:
    path = tmp_path / "notes.h5"
    path.write_text("status: converged\n")
    with pytest.raises(ResultFileError, match=r"notes\.h5: cannot open result file \(not an HDF5"):
        hdf5.read_any(path)


@pytest.mark.parametrize("keep", [0.05, 0.5, 0.95])
def test_truncated_file_is_a_result_file_error(tmp_path: Path, keep: float) -> None:
    path = hdf5.write_plan(tmp_path / "plan.h5", random_plan(np.random.default_rng(14)))
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(ResultFileError, match=r"plan\.h5: cannot (open|read) result file"):
        hdf5.read_plan(path)


def test_missing_dataset_is_a_result_file_error(tmp_path: Path) -> None:
    path = hdf5.write_plan(tmp_path / "plan.h5", random_plan(np.random.default_rng(15)))
    with h5py.File(path, "r+") as h5:
        del h5["stats/q_mean"]
    with pytest.raises(ResultFileError, match=r"plan\.h5: missing dataset /stats/q_mean"):
        hdf5.read_plan(path)


def test_other_format_version_is_a_result_file_error(tmp_path: Path) -> None:
    path = hdf5.write_plan(tmp_path / "plan.h5", random_plan(np.random.default_rng(16)))
    with h5py.File(path, "r+") as h5:
        h5.attrs["format_version"] = RESULT_FORMAT_VERSION + 98
    message = (
        rf"plan\.h5: result format version {RESULT_FORMAT_VERSION + 98}; this motionuq "
        rf"\({re.escape(__version__)}\) reads format version {RESULT_FORMAT_VERSION}"
    )
    with pytest.raises(ResultFileError, match=message):
        hdf5.read_plan(path)
    with pytest.raises(ResultFileError, match=message):
        hdf5.update_sections(path, {"certify": {}})


def test_hdf5_file_of_someone_else_is_a_result_file_error(tmp_path: Path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as h5:
        h5["x"] = np.ones(3)
    with pytest.raises(ResultFileError, match="not a motionuq result file"):
        hdf5.read_any(path)


def test_kind_is_checked(tmp_path: Path) -> None:
    plan = hdf5.write_plan(tmp_path / "plan.h5", random_plan(np.random.default_rng(17)))
    sweep = hdf5.write_pareto(tmp_path / "s-pareto.h5", ParetoRecord(YAML, np.array([0.5])))
    with pytest.raises(ResultFileError, match="is a 'plan' result file, expected 'pareto'"):
        hdf5.read_pareto(plan)
    with pytest.raises(ResultFileError, match="is a 'pareto' result file, expected 'plan'"):
        hdf5.read_plan(sweep)
    assert isinstance(hdf5.read_any(plan), PlanRecord)
    assert isinstance(hdf5.read_any(sweep), ParetoRecord)


# --------------------------------------------------------------------------- Pareto sweeps


def _sweep(rng: np.random.Generator, weights: np.ndarray, solved: list[int]) -> ParetoRecord:
    points = {}
    for i in solved:
        plan = random_plan(rng, status="converged" if i % 2 == 0 else "not-converged")
        points[i] = ParetoPoint(index=i, weight=float(weights[i]), plan=plan)
    return ParetoRecord(
        problem_yaml=YAML,
        weights=weights,
        points=points,
        attrs={"created": "2024-05-01T12:00:00Z", "points_planned": len(weights), "tags": ["a"]},
    )


def test_pareto_round_trip_with_three_points(tmp_path: Path) -> None:
    record = _sweep(np.random.default_rng(18), np.linspace(0, 1, 3), [0, 1, 2])
    record.points[1].plan.sections = {"sobol": {"first": np.ones((11, 1))}}
    path = hdf5.write_pareto(tmp_path / "arm-pareto.h5", record)
    _assert_same(hdf5.read_pareto(path), record)
    _assert_same(hdf5.read_any(path), record)
    with h5py.File(path, "r") as h5:
        assert h5.attrs["kind"] == "pareto" and h5.attrs["format_version"] == 1
        # identity: HDF5 round trips of the written values (here and in the loop).
        np.testing.assert_array_equal(h5.attrs["weights"], record.weights)  # identity, above
        assert list(h5["points"]) == ["000", "001", "002"]
        for i, point in record.points.items():
            node = h5[f"points/{i:03d}"]
            assert node.attrs["weight"] == point.weight
            assert node.attrs["effort"] == point.effort
            assert node.attrs["terminal_variance"] == point.terminal_variance
            # identity: an HDF5 round trip.
            np.testing.assert_array_equal(  # identity, above
                node.attrs["terminal_error_std"], point.plan.terminal_error_std
            )
            assert node.attrs["status"] == point.plan.status
            assert node["solution/control_points"].shape == (6, 2)
            assert node["stats/q_mean"].shape == (11, 2)
            assert "format_version" not in node.attrs


def test_pareto_points_added_one_by_one(tmp_path: Path) -> None:
    weights = np.linspace(0, 1, 5)
    record = _sweep(np.random.default_rng(19), weights, [3, 0, 4])
    path = tmp_path / "arm-pareto.h5"
    for i in (3, 0, 4):  # out of order, as parallel workers finish
        hdf5.write_pareto_point(path, record.points[i], YAML, weights)
        assert _folder_names(tmp_path) == ["arm-pareto.h5"]
    back = hdf5.read_pareto(path)
    assert list(back.points) == [0, 3, 4]  # 1 and 2 not solved: no group
    _assert_same(back.points, record.points)
    # identity: an HDF5 round trip.
    np.testing.assert_array_equal(back.weights, weights)  # identity, above
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", back.attrs["created"])
    with h5py.File(path, "r") as h5:
        assert list(h5["points"]) == ["000", "003", "004"]


def test_pareto_point_replaced_keeps_the_others_and_the_file_size(tmp_path: Path) -> None:
    rng = np.random.default_rng(20)
    weights = np.linspace(0, 1, 3)
    record = _sweep(rng, weights, [0, 1, 2])
    path = hdf5.write_pareto(tmp_path / "arm-pareto.h5", record)
    size = path.stat().st_size
    for _ in range(3):
        new = ParetoPoint(index=1, weight=0.5, plan=random_plan(rng, status="infeasible"))
        hdf5.write_pareto_point(path, new, YAML, weights)
    back = hdf5.read_pareto(path)
    _assert_same(back.points[1], new)
    _assert_same(back.points[0], record.points[0])
    _assert_same(back.points[2], record.points[2])
    _assert_same(back.attrs, record.attrs)
    # The file is rebuilt object by object, so a replaced point leaves no dead space.
    assert path.stat().st_size <= 1.1 * size


def test_pareto_point_refuses_a_sweep_of_another_problem(tmp_path: Path) -> None:
    rng = np.random.default_rng(21)
    weights = np.linspace(0, 1, 3)
    record = _sweep(rng, weights, [0])
    path = hdf5.write_pareto(tmp_path / "arm-pareto.h5", record)
    point = ParetoPoint(index=1, weight=0.5, plan=random_plan(rng))
    with pytest.raises(ResultFileError, match="holds a sweep of another problem"):
        hdf5.write_pareto_point(path, point, YAML + "x: 1\n", weights)
    with pytest.raises(ResultFileError, match="holds a sweep with weights"):
        hdf5.write_pareto_point(path, point, YAML, np.linspace(0, 1, 4))
    bad = ParetoPoint(index=1, weight=0.5, plan=random_plan(rng))
    bad.plan.attrs["oops"] = object()
    with pytest.raises(TypeError, match="oops"):
        hdf5.write_pareto_point(path, bad, YAML, weights)
    _assert_same(hdf5.read_pareto(path), record)
    assert _folder_names(tmp_path) == ["arm-pareto.h5"]


def test_pareto_mismatched_point_index_is_refused(tmp_path: Path) -> None:
    record = _sweep(np.random.default_rng(22), np.linspace(0, 1, 3), [0])
    record.points[2] = record.points.pop(0)
    with pytest.raises(ValueError, match="points\\[2\\] has index 0"):
        hdf5.write_pareto(tmp_path / "arm-pareto.h5", record)


# --------------------------------------------------------------------------- summaries


def test_summary_rows_show_the_key_facts() -> None:
    plan = random_plan(np.random.default_rng(23))
    plan.objective = {"effort": 12.3456789, "total": 12.3457, "terminal_variance": 1.23456789e-7}
    plan.constraints = {"max_violation": -0.000123456789}
    plan.timing = {
        "wall_seconds": 3.14159265,
        "function_evaluations": 42.0,
        "gradient_evaluations": 17,
        "iterations": 15,
    }
    plan.terminal_error_mean = np.array([1e-3, -2.5e-4])
    plan.terminal_error_std = np.array([1.0 / 3.0, 0.0])
    rows = dict(report.summary_rows(plan))
    assert list(rows)[:3] == ["status", "message", "objective total"]
    assert rows["status"] == "converged"
    assert rows["objective total"] == "12.3457"
    assert rows["objective effort"] == "12.3457"
    assert rows["objective terminal_variance"] == "1.23457e-07"
    assert rows["max violation"] == "-0.000123457"
    assert rows["terminal error mean [m]"] == "(0.001, -0.00025)"
    assert rows["terminal error std [m]"] == "(0.333333, 0)"
    assert rows["iterations"] == "15"
    assert rows["function evaluations"] == "42"
    assert rows["gradient evaluations"] == "17"
    assert rows["wall time [s]"] == "3.14159"
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in report.summary_rows(plan))


def test_summary_rows_of_an_empty_plan_show_dashes() -> None:
    plan = dataclasses.replace(random_plan(np.random.default_rng(24)), objective={}, timing={})
    rows = dict(report.summary_rows(plan))
    assert rows["iterations"] == "-" and rows["wall time [s]"] == "-"
    assert rows["max violation"] != "-"


def test_pareto_summary_rows_one_a_point() -> None:
    record = _sweep(np.random.default_rng(25), np.array([0.0, 0.25, 0.5]), [0, 2])
    record.points[0].plan.objective["effort"] = 10.123456789
    rows = report.pareto_summary_rows(record)
    assert len(report.PARETO_SUMMARY_COLUMNS) == 6
    assert [r[0] for r in rows] == ["0", "1", "2"]
    assert rows[0][1:3] == ("0", "10.1235")
    assert rows[0][5] == "converged"
    assert rows[1] == ("1", "0.25", "-", "-", "-", "pending")
    assert rows[2][4].startswith("(") and rows[2][5] == "converged"
