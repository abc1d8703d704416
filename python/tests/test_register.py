"""register(): ground truth on seeded clouds, layouts, the CLI on the same files, bad input."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import photofuse as pf
from photofuse._arrays import as_points

from conftest import (
    asymmetric_cloud, random_rotation, read_transform_json, rotation_angle_deg, short_decimals, write_ply,
    write_transform_json,
)


@pytest.fixture(scope="module")
def pair():
    """Target: 20k points of an asymmetric shape; source: 6k of them (70 % overlap region plus
    noise) moved by the inverse of a known similarity (scale 0.37)."""
    rng = np.random.default_rng(7)
    target = asymmetric_cloud(rng, 20000)
    truth = pf.Similarity(2.7, random_rotation(rng), np.array([0.4, -1.2, 2.5]))
    pick = rng.choice(len(target), 6000, replace=False)
    part = target[pick] + rng.normal(scale=0.003, size=(6000, 3))
    source = truth.inverse().apply(part)
    return source, target, truth


def check_truth(reg, truth):
    assert abs(reg.scale / truth.scale - 1) < 2e-3, reg.scale
    assert rotation_angle_deg(reg.rotation, truth.rotation) < 0.2
    assert np.linalg.norm(reg.translation - truth.translation) < 0.02
    assert reg.fitness > 0.9 and reg.rmse < 0.02


def test_ground_truth_with_coarse_search(pair):
    source, target, truth = pair
    reg = pf.register(source, target)
    check_truth(reg, truth)
    assert reg.stop_reason in ("converged_parameters", "converged_rmse", "max_iterations")
    assert reg.iterations >= 1 and reg.n_correspondences > 0
    # The matrix, the parts and apply() agree.
    m = reg.matrix
    assert np.allclose(m[:3, :3], reg.scale * reg.rotation, atol=1e-12)
    assert np.allclose(m[:3, 3], reg.translation, atol=1e-12) and np.array_equal(m[3], [0, 0, 0, 1])
    assert np.allclose(reg.apply(source), source @ m[:3, :3].T + m[:3, 3], atol=1e-10)
    assert np.allclose(pf.Similarity.from_matrix(m).rotation, reg.rotation, atol=1e-12)


def test_layouts_give_the_same_answer_and_rows_pass_without_a_copy(pair):
    source, target, truth = pair
    start = pf.Similarity(truth.scale * 1.05, truth.rotation, truth.translation + 0.05)
    ref = pf.register(source, target, init=start)
    check_truth(ref, truth)
    wide = np.zeros((len(source), 7))
    wide[:, 2:5] = source
    strided = wide[:, 2:5]
    view, kept = as_points(strided, "source")
    assert np.shares_memory(kept, wide) and view.stride_bytes == 56
    fortran = np.asfortranarray(source)
    _, kept_f = as_points(fortran, "source")
    assert not np.shares_memory(kept_f, fortran)  # the ABI needs x, y, z together: one copy
    for s in (strided, fortran, source[::-1][::-1], list(map(tuple, source))):
        r = pf.register(s, target, init=start)
        assert np.array_equal(r.matrix, ref.matrix)
    r32 = pf.register(source.astype(np.float32), target.astype(np.float32), init=start)
    check_truth(r32, truth)


@pytest.mark.parametrize(
    "args,kwargs",
    [
        ([], {}),
        (["--no-coarse", "--scale-bounds", "0.5,8", "--max-iterations", "12"],
         {"coarse": False, "scale_bounds": (0.5, 8.0), "max_iterations": 12}),
        (["--rigid", "--max-iterations", "7", "--init", "INIT"], {"estimate_scale": False, "max_iterations": 7, "init": "INIT"}),
    ],
)
def test_same_transform_as_the_cli(cli, pair, tmp_path, args, kwargs):
    source, target, truth = pair
    write_ply(tmp_path / "s.ply", source)
    write_ply(tmp_path / "t.ply", target)
    if "init" in kwargs:
        start = short_decimals(pf.Similarity(2.5, truth.rotation, truth.translation + 0.05))
        write_transform_json(tmp_path / "init.json", start)
        args = [a if a != "INIT" else str(tmp_path / "init.json") for a in args]
        kwargs = dict(kwargs, init=start)
    cli("register", "--source", tmp_path / "s.ply", "--target", tmp_path / "t.ply",
        "--out-transform", tmp_path / "tr.json", "--quiet", *args)
    want = read_transform_json(tmp_path / "tr.json")
    reg = pf.register(source, target, **kwargs)
    assert abs(reg.scale - want["scale"]) <= 1e-12 * want["scale"]
    assert np.max(np.abs(reg.rotation - np.array(want["rotation"]))) <= 1e-12
    assert np.max(np.abs(reg.translation - np.array(want["translation"]))) <= 1e-12 * max(1, np.abs(want["translation"]).max())
    assert abs(reg.rmse - want["rmse"]) <= 1e-12 and abs(reg.fitness - want["fitness"]) <= 1e-12
    assert reg.iterations == want["iterations"] and reg.stop_reason == want["stop_reason"]


@pytest.mark.parametrize(
    "source,exc,words",
    [
        (np.zeros((10, 2)), pf.InvalidArgumentError, ["`source`", "(N, 3)", "(10, 2)"]),
        (np.zeros((10, 3), dtype=np.int64), pf.InvalidArgumentError, ["`source`", "float32 or float64", "int64"]),
        (np.zeros(30), pf.InvalidArgumentError, ["`source`", "(30,)"]),
        ("not points", pf.InvalidArgumentError, ["`source`"]),
    ],
)
def test_bad_arrays_are_named(pair, source, exc, words):
    with pytest.raises(exc) as e:
        pf.register(source, pair[1])
    for w in words:
        assert w in str(e.value), str(e.value)


def test_nan_is_named_with_its_index(pair):
    s = pair[0].copy()
    s[42, 1] = np.nan
    with pytest.raises(pf.NonFiniteInputError, match="point 42"):
        pf.register(s, pair[1])
    t = pair[1].astype(np.float32)
    t[7, 0] = np.inf
    with pytest.raises(pf.NonFiniteInputError, match="`target`: point 7"):
        pf.register(pair[0], t)


def test_library_errors_carry_status_and_message(pair):
    with pytest.raises(pf.DataError) as e:
        pf.register(np.array([[0.0, 0, 0], [1, 0, 0]]), pair[1])
    assert e.value.status == 101 and e.value.message and "status 101" in str(e.value)
    with pytest.raises(pf.InvalidArgumentError) as e:
        pf.register(pair[0], pair[1], max_samples=1)
    assert e.value.status == 2 and "max_samples" in e.value.message


@pytest.mark.parametrize(
    "kwargs,words",
    [
        ({"scale_bounds": (2.0, 1.0)}, "scale_bounds"),
        ({"scale_bounds": "wide"}, "scale_bounds"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"no_such_thing": 1}, "no_such_thing"),
        ({"init": np.eye(3)}, "`init`"),
        ({"init": np.diag([1.0, 1, -1, 1])}, "determinant"),
    ],
)
def test_bad_parameters_are_named(pair, kwargs, words):
    with pytest.raises(pf.InvalidArgumentError, match=words):
        pf.register(pair[0], pair[1], **kwargs)


def test_the_gil_is_released_during_the_call(pair):
    source, target, _ = pair
    big = np.concatenate([target] * 5)
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    pf.register(source, big, init=pf.Similarity(2.7, np.eye(3), np.zeros(3)), max_iterations=15)
    end = time.perf_counter()
    done.set()
    t.join()
    during = [x for x in ticks if start < x < end]
    assert end - start > 0.05
    assert len(during) > 0.3 * (end - start) / 0.0011, (len(during), end - start)
