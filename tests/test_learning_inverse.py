"""InverseHysteresisModel: learns a known Prandtl-Ishlinskii inverse, batch == streaming bit for bit, safe
model files (round trip, tampering, truncation, versions), range warnings and bad input."""
import json
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from lsffc_cosim import InverseHysteresisModel
from lsffc_cosim.learning.hysteresis import stop_operator
from lsffc_cosim.learning.inverse import OutOfRangeWarning

DT = 1e-3


def record(n=1500, amp=0.01, f=2.0, seed=0):
    t = np.arange(n) * DT
    rng = np.random.default_rng(seed)
    x = amp * np.sin(2 * np.pi * f * t) * np.minimum(1.0, t / 0.3) + 0.2 * amp * np.sin(2 * np.pi * 5.3 * t + seed)
    x += 1e-5 * rng.normal(size=n).cumsum() / np.sqrt(n)
    return t, x


def pi_valve(x, n_ops=12):
    """A known inverse: v = a x + c xdot + sum_i w_i s_{r_i}(x) with the model's own thresholds (Eq. 6)."""
    r = np.arange(1, n_ops + 1) / (n_ops + 1) * np.max(np.abs(x))
    w = np.linspace(40.0, 5.0, n_ops)
    xdot = np.concatenate([[0.0], np.diff(x) / DT])
    return 30.0 * x + 0.05 * xdot + w @ stop_operator(x, r)


def test_linear_model_recovers_prandtl_ishlinskii_inverse():
    _, x = record()
    v = pi_valve(x)
    m = InverseHysteresisModel(n_operators=12, kernel="linear", tune=False, gamma=1e8, clip_output=False)
    m.fit(x, v, DT)
    assert m.solver_ == "primal"
    # a different test signal inside the training range; the true inverse uses the training thresholds
    _, xt = record(n=1200, amp=0.008, f=3.0, seed=1)
    r = m.thresholds_
    vt = 30.0 * xt + 0.05 * np.concatenate([[0.0], np.diff(xt) / DT]) + np.linspace(40, 5, 12) @ stop_operator(xt, r)
    err = m.predict(xt, DT) - vt
    assert np.max(np.abs(err)) < 1e-5 * np.max(np.abs(vt))


def _models():
    _, x = record()
    _, x2 = record(seed=3, amp=0.012)
    v, v2 = pi_valve(x) ** 3 * 1e-1 + pi_valve(x), pi_valve(x2) ** 3 * 1e-1 + pi_valve(x2)
    e = np.column_stack([np.cos(np.arange(x.size) * 0.01), np.sin(np.arange(x.size) * 0.003)])
    e2 = np.column_stack([np.cos(np.arange(x2.size) * 0.013), np.sin(np.arange(x2.size) * 0.002)])
    yield "linear", dict(kernel="linear", tune=False, gamma=100.0), (x, v, None)
    yield "rbf-dual", dict(kernel="rbf", tune=False, gamma=50.0, solver="dual", lags=2, n_operators=8,
                           derivative="filtered", derivative_cutoff_hz=40.0), (x[:600], v[:600], None)
    yield "nystrom-extra", dict(kernel="rbf", tune=False, gamma=50.0, solver="nystrom", n_components=80,
                                n_operators=10, extra_derivative=True, extra_names=["u_v", "fb_v"],
                                stop_inputs=("x", "xdot"), random_state=0), ([x, x2], [v, v2], [e, e2])
    yield "poly", dict(kernel="poly", degree=2, tune=False, gamma=10.0, solver="dual", n_operators=6),\
        (x[:500], v[:500], None)
    yield "linear-stop-range", dict(kernel="linear", tune=False, gamma=100.0, n_operators=6,
                                    stop_inputs=("x", "xdot"), stop_range=0.5, lags=2), (x, v, None)


@pytest.mark.parametrize("name, kw, dat", list(_models()), ids=[m[0] for m in _models()])
def test_batch_equals_streaming_and_file_round_trip(name, kw, dat, tmp_path):
    x, v, e = dat
    m = InverseHysteresisModel(**kw).fit(x, v, DT, extra=e)
    xs = x[0] if isinstance(x, list) else x
    es = e[0] if isinstance(e, list) else e
    pred = m.predict(xs, DT, extra=es)
    m.reset()
    stream = np.array([m.step(xs[k], None if es is None else es[k]) for k in range(xs.size)])
    assert np.array_equal(pred, stream)
    fast = m.predict(xs, DT, extra=es, exact=False)
    np.testing.assert_allclose(fast, pred, rtol=1e-9, atol=1e-9 * np.abs(pred).max())
    assert np.sqrt(np.mean((pred - (v[0] if isinstance(v, list) else v)) ** 2)) < 0.2 * np.std(v[0] if
                                                                                             isinstance(v, list) else v)
    path = tmp_path / "model.npz"
    m.save(path)
    with np.load(path, allow_pickle=False) as npz:       # plain arrays + JSON, readable without pickles
        meta = json.loads(str(npz["__meta__"]))
    assert meta["format_version"] == 1 and meta["model"]["feature_spec"]["columns"] == m.feature_names_
    back = InverseHysteresisModel.load(path)
    assert np.array_equal(back.predict(xs, DT, extra=es), pred)
    back.reset()
    assert np.array_equal(np.array([back.step(xs[k], None if es is None else es[k]) for k in range(50)]),
                          pred[:50])
    assert back.x_range_ == m.x_range_ and back.v_range_ == m.v_range_
    np.testing.assert_array_equal(back.thresholds_, m.thresholds_)


def test_stop_range_puts_the_thresholds_on_the_lowest_part_of_the_range_and_recovers_a_play_inverse():
    """stop_range f: thresholds r_i = i/(n+1) f max|input|; a command that jumps by a small play at every reversal
    of the velocity trend (v = a xdot + sum_i w_i s_{r_i}(xdot), thresholds at 1-5 % of max|xdot|) is recovered by
    the linear model on another signal; a bad stop_range is refused."""
    _, x = record()
    xdot = np.concatenate([[0.0], np.diff(x) / DT])
    n = 5
    r = np.arange(1, n + 1) / (n + 1) * 0.05 * np.max(np.abs(xdot))
    w = np.linspace(2.0, 0.5, n)

    def truth(xx):
        xd = np.concatenate([[0.0], np.diff(xx) / DT])
        return 0.05 * xd + w @ stop_operator(xd, r)

    m = InverseHysteresisModel(n_operators=n, kernel="linear", stop_inputs=("xdot",), stop_range=0.05, tune=False,
                               gamma=1e8, clip_output=False).fit(x, truth(x), DT)
    np.testing.assert_allclose(m.features_.banks_["xdot"].thresholds_, r, rtol=1e-12)
    full = InverseHysteresisModel(n_operators=n, kernel="linear", stop_inputs=("xdot",), tune=False).fit(
        x, truth(x), DT)
    np.testing.assert_allclose(m.features_.banks_["xdot"].thresholds_,
                               0.05 * full.features_.banks_["xdot"].thresholds_, rtol=1e-12)
    _, xt = record(n=1200, amp=0.008, f=3.0, seed=1)
    vt = truth(xt)
    assert np.max(np.abs(m.predict(xt, DT) - vt)) < 1e-5 * np.max(np.abs(vt))
    for bad in (0.0, 1.5, -0.1, True, "0.1"):
        with pytest.raises(ValueError, match="stop_range"):
            InverseHysteresisModel(n_operators=3, kernel="linear", stop_range=bad, tune=False).fit(x, truth(x), DT)


def test_public_pieces_reproduce_prediction():
    """The documented algebra (docstring of inverse.py) evaluated by hand equals predict()."""
    _, x = record(n=400)
    v = pi_valve(x, 5)
    m = InverseHysteresisModel(n_operators=5, kernel="rbf", tune=False, gamma=20.0, sigma2=3.0, solver="dual",
                               clip_output=False).fit(x, v, DT)
    F = m.transform_features(x, DT)
    assert F.shape[1] == len(m.feature_names_) == 2 + 5
    Z = (F - m.x_mean_) / m.x_scale_
    d2 = ((Z[:, None, :] - m.support_vectors_[None]) ** 2).sum(-1)
    f = np.exp(-d2 / (2 * m.sigma2_)) @ m.alpha_ + m.b_
    np.testing.assert_allclose(m.predict(x, DT), m.y_mean_ + m.y_scale_ * f, rtol=1e-10, atol=1e-10)


def test_tuned_fit_and_clamp():
    _, x = record(n=1200)
    v = pi_valve(x)
    m = InverseHysteresisModel(n_operators=10, kernel="rbf", tune=True, cost="cv", folds=5, blocked=True,
                               tune_max_samples=300, random_state=0).fit(x, v, DT)
    assert m.tuning_["n_rows"] == 300 and m.tuning_["n_evaluations"] > 100
    assert m.gamma_ == m.tuning_["gamma"] and m.solver_ == "dual"
    p = m.predict(x, DT)
    assert np.all(p >= m.output_clip_[0]) and np.all(p <= m.output_clip_[1])
    assert np.sqrt(np.mean((p - v) ** 2)) < 0.05 * np.std(v)
    again = InverseHysteresisModel(n_operators=10, kernel="rbf", tune=True, cost="cv", folds=5, blocked=True,
                                   tune_max_samples=300, random_state=0).fit(x, v, DT)
    assert np.array_equal(again.predict(x, DT), p)


def test_out_of_range_warns_once():
    _, x = record(n=500)
    m = InverseHysteresisModel(n_operators=5, kernel="linear", tune=False).fit(x, pi_valve(x, 5), DT)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        m.predict(x, DT)
        assert not w
        m.predict(2 * x, DT)
        m.predict(3 * x, DT)
        m.reset()
        m.step(5 * x.max())
    assert sum(issubclass(i.category, OutOfRangeWarning) for i in w) == 1


def test_model_file_errors(tmp_path):
    _, x = record(n=400)
    m = InverseHysteresisModel(n_operators=4, kernel="linear", tune=False).fit(x, pi_valve(x, 4), DT)
    good = tmp_path / "m.npz"
    m.save(good)
    raw = good.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match="truncated or corrupt"):
        InverseHysteresisModel.load(tmp_path / "trunc.npz")
    (tmp_path / "text.npz").write_text("hello")
    with pytest.raises(ValueError, match="model file"):
        InverseHysteresisModel.load(tmp_path / "text.npz")
    with pytest.raises(FileNotFoundError):
        InverseHysteresisModel.load(tmp_path / "missing.npz")
    with np.load(good, allow_pickle=False) as npz:
        entries = {k: npz[k] for k in npz.files}

    def rewrite(name, **changes):
        e = dict(entries)
        e.update(changes)
        with open(tmp_path / name, "wb") as fh:
            np.savez(fh, **e)
        return tmp_path / name

    tampered = entries["coef"].copy()
    tampered[0] += 1e-9
    with pytest.raises(ValueError, match="array 'coef' checksum"):
        InverseHysteresisModel.load(rewrite("t1.npz", coef=tampered))
    meta = json.loads(str(entries["__meta__"]))
    meta["model"]["lssvr"]["gamma"] = 5.0
    with pytest.raises(ValueError, match="metadata checksum"):
        InverseHysteresisModel.load(rewrite("t2.npz", __meta__=np.array(json.dumps(meta))))

    import hashlib

    def signed(meta_dict):
        text = json.dumps(meta_dict)
        return dict(__meta__=np.array(text), __meta_sha256__=np.array(hashlib.sha256(text.encode()).hexdigest()))

    newer = json.loads(str(entries["__meta__"]))
    newer["format_version"] = 99
    with pytest.raises(ValueError, match="format_version 99"):
        InverseHysteresisModel.load(rewrite("t3.npz", **signed(newer)))
    other = json.loads(str(entries["__meta__"]))
    other["kind"] = "PIDF"
    with pytest.raises(ValueError, match="expected 'InverseHysteresisModel'"):
        InverseHysteresisModel.load(rewrite("t4.npz", **signed(other)))
    broken = json.loads(str(entries["__meta__"]))
    del broken["model"]["feature_spec"]["dt"]
    with pytest.raises(ValueError, match="incomplete or incompatible"):
        InverseHysteresisModel.load(rewrite("t5.npz", **signed(broken)))
    with zipfile.ZipFile(good) as z:
        assert all(not n.endswith(".pkl") for n in z.namelist())


def test_bad_input():
    t, x = record(n=300)
    v = pi_valve(x, 3)
    def M(**kw):
        return InverseHysteresisModel(n_operators=3, kernel="linear", tune=False, **kw)

    xn = x.copy()
    xn[10] = np.nan
    with pytest.raises(ValueError, match="x contains NaN"):
        M().fit(xn, v, DT)
    with pytest.raises(ValueError, match="v has 299 samples but x has 300"):
        M().fit(x, v[:-1], DT)
    with pytest.raises(ValueError, match="x is empty"):
        M().fit(x[:0], v[:0], DT)
    with pytest.raises(ValueError, match="1 sample"):
        M().fit(x[:1], v[:1], DT)
    with pytest.raises(ValueError, match="dt"):
        M().fit(x, v, 0.0)
    tb = t.copy()
    tb[100] = tb[98]
    with pytest.raises(ValueError, match="not strictly increasing at sample 100"):
        M().fit(x, v, tb)
    with pytest.raises(ValueError, match="'extra_0' is constant"):
        M().fit(x, v, DT, extra=np.ones(300))
    with pytest.raises(ValueError, match="gamma"):
        M(gamma=-1.0).fit(x, v, DT)
    with pytest.raises(ValueError, match="sigma2"):
        InverseHysteresisModel(n_operators=3, tune=False, sigma2=0.0).fit(x, v, DT)
    m = M().fit(x, v, t)                 # a uniform time vector is accepted as dt
    assert m.dt_ == pytest.approx(DT)
    with pytest.raises(ValueError, match="differs from the training sample time"):
        m.predict(x, 2 * DT)
    with pytest.raises(ValueError, match="extra given"):
        m.predict(x, DT, extra=np.ones(300))
    me = M().fit(x, v, DT, extra=np.sin(np.arange(300.0)))
    with pytest.raises(ValueError, match="extra is required"):
        me.predict(x, DT)
    me.reset()
    with pytest.raises(ValueError, match="extra_k is required"):
        me.step(0.0)


def test_max_train_samples_subsamples_rows_after_features():
    _, x = record(n=1000)
    v = pi_valve(x, 6)
    m = InverseHysteresisModel(n_operators=6, kernel="rbf", solver="dual", tune=False, gamma=30.0,
                               max_train_samples=250).fit(x, v, DT)
    assert m.n_train_rows_ == 1000 and m.support_vectors_.shape[0] == 250
    assert m.v_range_ == (v.min(), v.max()) and m.x_range_ == (x.min(), x.max())   # ranges of all rows
    F = m.transform_features(x, DT)
    Z = (F[::4] - m.x_mean_) / m.x_scale_        # every 4th row of the full-record features
    np.testing.assert_allclose(m.support_vectors_, Z, rtol=0, atol=1e-12)
    p = m.predict(x, DT)
    m.reset()
    assert np.array_equal(p, [m.step(a) for a in x])
    for bad in (dict(max_train_samples=1), dict(tune_max_samples=0.5), dict(clip_margin=-1.0)):
        with pytest.raises(ValueError, match=list(bad)[0]):
            InverseHysteresisModel(n_operators=3, kernel="linear", **bad).fit(x, v, DT)


def _same_state(a, b):
    if a.keys() != b.keys():
        return False
    if not a["started"]:
        return True
    return (a["dx"] == b["dx"] and a["lagbuf"] == b["lagbuf"] and a["dex"] == b["dex"]
            and a["play"].keys() == b["play"].keys()
            and all(np.array_equal(a["play"][n], b["play"][n]) for n in a["play"]))


@pytest.mark.parametrize("name, kw, dat", list(_models()), ids=[m[0] for m in _models()])
def test_peek_is_non_committing_and_peek_commit_equals_predict(name, kw, dat):
    """A master probing provisional inputs (peek) between samples must not touch the memory: peek + commit of the
    final input of each sample reproduces batch predict bit for bit, and get_state ignores a pending peek."""
    x, v, e = dat
    m = InverseHysteresisModel(**kw).fit(x, v, DT, extra=e)
    xs = x[0] if isinstance(x, list) else x
    es = e[0] if isinstance(e, list) else e
    n = min(300, xs.size)
    pred = m.predict(xs[:n], DT, extra=None if es is None else es[:n])
    m.reset()
    rng = np.random.default_rng(7)
    got = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutOfRangeWarning)     # provisional inputs may leave the range
        for k in range(n):
            ek = None if es is None else es[k]
            before = m.get_state()
            for _ in range(int(rng.integers(0, 3))):
                m.peek(xs[k] + rng.normal(scale=0.3 * np.std(xs)), None if ek is None else ek + 0.1)
            assert _same_state(m.get_state(), before)
            got.append(m.peek(xs[k], ek))
            m.commit()
    assert np.array_equal(np.array(got), pred)


def test_commit_needs_a_peek_and_set_state_drops_it():
    _, x = record(n=300)
    m = InverseHysteresisModel(n_operators=6, kernel="linear", tune=False).fit(x, pi_valve(x, 6), DT)
    m.reset()
    with pytest.raises(RuntimeError, match="peek"):
        m.commit()
    ref = m.predict(x, DT)
    for k in range(100):
        m.step(x[k])
    saved = m.get_state()
    m.peek(x[100])
    m.commit()
    m.peek(x[101])
    m.set_state(saved)                   # restore: the pending sample is gone, memory back at sample 100
    with pytest.raises(RuntimeError, match="peek"):
        m.commit()
    assert np.array_equal([m.step(x[k]) for k in range(100, 300)], ref[100:])
    with pytest.raises(ValueError, match="play vector"):
        m.set_state({**saved, "play": {"x": np.zeros(3)}})


def test_streaming_state_format_is_the_feature_builders():
    """get_state stays interchangeable with FeatureBuilder's streaming state (FMU state files hold it)."""
    _, x = record(n=200)
    m = InverseHysteresisModel(n_operators=5, kernel="linear", tune=False, lags=2, derivative="filtered",
                               derivative_cutoff_hz=30.0, stop_inputs=("x", "xdot")).fit(x, pi_valve(x, 5), DT)
    m.reset()
    assert m.get_state() == {"started": False}
    fb = m.features_
    fb.reset()
    for k in range(50):
        Fk = fb.step(x[k])
        assert m.step(x[k]) == m._f_row(Fk)          # the reference recursion of features.py, unchanged
    b = fb.get_state()
    assert _same_state(m.get_state(), b)
    m.set_state(b)
    assert m.step(x[50]) == m._f_row(fb.step(x[50]))


def test_pickle_and_deepcopy_keep_the_streaming_state_and_do_not_share_buffers():
    """Fitted models travel to process pools / Dask workers: a copy continues the stream bit for bit and has its
    own evaluator (stepping the copy leaves the original untouched)."""
    import copy
    import pickle

    _, x = record(n=400)
    m = InverseHysteresisModel(n_operators=6, kernel="rbf", tune=False, solver="dual", gamma=20.0, lags=1)
    m.fit(x, pi_valve(x, 6), DT)
    xt = 0.9 * x
    ref = m.predict(xt, DT)
    m.reset()
    for k in range(150):
        m.step(xt[k])
    for dup in (pickle.loads(pickle.dumps(m)), copy.deepcopy(m)):
        assert dup._f_row is not m._f_row
        assert np.array_equal([dup.step(xt[k]) for k in range(150, 400)], ref[150:])
    assert np.array_equal([m.step(xt[k]) for k in range(150, 400)], ref[150:])


@pytest.mark.parametrize("kernel", ["linear", "rbf"])
def test_model_files_of_version_0_1_0_still_load_and_predict_the_same(kernel):
    """Files written by lsffc-cosim 0.1.0 (positional-or-keyword parameters, a hand-kept parameter list): the
    current reader takes them, and the model predicts what 0.1.0 predicted (saved beside the file)."""
    data = Path(__file__).parent / "data"
    model = InverseHysteresisModel.load(data / f"inverse_{kernel}_v0_1_0.npz")
    assert model.kernel == kernel and model.lags == 2 and model.n_operators == 6
    x, v = np.loadtxt(data / f"inverse_{kernel}_v0_1_0_prediction.csv", delimiter=",").T
    assert np.array_equal(model.predict(x, 1e-3), v)


def test_parameters_are_keyword_only_and_derived_from_the_signature():
    import inspect

    sig = inspect.signature(InverseHysteresisModel.__init__)
    names = [p.name for p in sig.parameters.values() if p.name != "self"]
    assert all(sig.parameters[n].kind is inspect.Parameter.KEYWORD_ONLY for n in names)
    with pytest.raises(TypeError):
        InverseHysteresisModel(20)
    m = InverseHysteresisModel(kernel="linear", lags=3)
    assert sorted(m.get_params()) == sorted(names)
    assert m.set_params(lags=4, gamma=2.0) is m and (m.lags, m.gamma) == (4, 2.0)
    with pytest.raises(ValueError, match="lags_typo|Invalid parameter"):
        m.set_params(lags_typo=1)
    # the repr is the call that makes the same estimator
    assert "lags=4" in repr(m) and len(repr(m)) < 100
    assert eval(repr(m), {"InverseHysteresisModel": InverseHysteresisModel}).get_params() == m.get_params()
