"""report.results.probability_of_improvement_fast gives what rliable gives: the same point estimate and the
same 95 % percentile interval (the same bootstrap draws from numpy's global generator), to rounding."""

import warnings

import numpy as np
import pytest

import report.results as R


def rliable_reference(scores, baseline, seed, reps):
    """The computation p_improvement did before: rliable's metric under its stratified bootstrap."""
    from rliable import metrics

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # arch's FutureWarning on random_state
        point, ci = R._interval_estimates({"pair": (scores, baseline)}, metrics.probability_of_improvement, seed, reps)
    return float(np.ravel(point["pair"])[0]), *map(float, np.ravel(ci["pair"])[:2])


def assert_same(scores, baseline, seed, reps):
    fast = R.probability_of_improvement_fast(scores, baseline, seed, reps)
    ref = rliable_reference(scores, baseline, seed, reps)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
    return fast


# runs of X, runs of Y, scenes; the values the scores take (None: continuous, no ties)
SHAPES = [
    (3, 5, 5, (0.0, 0.5, 1.0)),  # success rates of few episodes: many ties
    (5, 3, 4, (0.0, 1.0)),
    (4, 4, 3, None),  # equal run counts: columns of X and Y can be drawn equal
    (1, 3, 2, (0.0, 0.5, 1.0)),  # one run: its interval has no seed-to-seed spread
]


@pytest.mark.parametrize(("nx", "ny", "scenes", "values"), SHAPES)
def test_random_score_matrices_give_rliables_numbers(nx, ny, scenes, values):
    rng = np.random.default_rng(nx * 100 + ny * 10 + scenes)
    if values is None:
        x, y = rng.random((nx, scenes)), rng.random((ny, scenes))
    else:
        x, y = rng.choice(values, (nx, scenes)), rng.choice(values, (ny, scenes))
    point, low, high = assert_same(x, y, seed=0, reps=200)
    assert low <= point <= high or nx == 1
    if nx > 1:
        assert low < high  # a real interval, not one both sides give trivially


def test_equal_matrices_give_one_half():
    x = np.array([[0.0, 0.5, 1.0], [1.0, 1.0, 0.0], [0.5, 0.0, 0.5]])
    point, low, high = assert_same(x, x.copy(), seed=0, reps=100)
    assert point == 0.5
    assert low < 0.5 < high


def test_the_seed_picks_the_resamples():
    rng = np.random.default_rng(7)
    x, y = rng.choice((0.0, 0.5, 1.0), (4, 5)), rng.choice((0.0, 0.5, 1.0), (3, 5))
    a = assert_same(x, y, seed=0, reps=100)
    b = assert_same(x, y, seed=1, reps=100)
    assert a[0] == b[0]
    assert a[1:] != b[1:]


def test_a_nan_score_gives_what_rliable_gives():
    x = np.array([[0.0, 0.5], [np.nan, 1.0], [1.0, 0.5]])
    y = np.array([[0.5, 0.5], [0.0, 1.0], [1.0, 0.0]])
    fast = R.probability_of_improvement_fast(x, y, 0, 50)
    np.testing.assert_allclose(fast, rliable_reference(x, y, 0, 50), rtol=0, atol=1e-9, equal_nan=True)
    assert np.isnan(fast[0])


def test_the_global_generator_is_given_back():
    np.random.seed(12345)  # noqa: NPY002
    before = np.random.get_state()  # noqa: NPY002
    R.probability_of_improvement_fast(np.zeros((3, 2)), np.ones((2, 2)), 0, 20)
    after = np.random.get_state()  # noqa: NPY002
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2:] == after[2:]


def test_scene_counts_must_agree():
    with pytest.raises(ValueError):
        R.probability_of_improvement_fast(np.zeros((3, 2)), np.ones((3, 3)), 0, 10)


@pytest.fixture(scope="module")
def committed():
    records = R.load_records("results/objplace_ahead_small")
    return {(m, k): R.score_matrix(rs, k) for m, rs in records.items() for k in ("success", "spl")}


def test_committed_records_give_rliables_numbers(committed):
    assert len(committed) >= 4
    rgbd, rand = committed[("rgbd", "success")], committed[("random", "success")]
    pairs = [
        (rgbd, rand),
        (rand, rgbd),
        (committed[("rgbd", "spl")], committed[("random", "spl")]),
        (rand, rand[::-1, ::-1]),  # runs and scenes turned round: a pair with a real interval
    ]
    for x, y in pairs:
        assert_same(x, y, seed=0, reps=100)
    _, low, high = R.probability_of_improvement_fast(*pairs[-1], 0, 100)
    assert low < high


def test_p_improvement_uses_the_fast_computation(monkeypatch, committed):
    from rliable import metrics

    x, y = committed[("random", "success")], committed[("random", "success")][::-1, ::-1]
    expected = rliable_reference(x, y, 0, 60)

    def refuse(*args):
        raise AssertionError("p_improvement called rliable's per-resample metric")

    monkeypatch.setattr(metrics, "probability_of_improvement", refuse)
    monkeypatch.setattr(R, "P_IMPROVEMENT_REPS", 60)
    monkeypatch.setattr(R, "P_IMPROVEMENT_CACHE", None)
    np.testing.assert_allclose(R.p_improvement(x, y, 0), expected, rtol=0, atol=1e-9)
