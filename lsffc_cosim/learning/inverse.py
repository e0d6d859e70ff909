"""`InverseHysteresisModel`: x (desired displacement) -> v (valve command), paper Fig. 4.

Pipeline (every fitted piece is a plain public attribute, so it can be re-expressed symbolically, e.g. in
CasADi, without reading this code):

1. Features F_k (``features_`` is the fitted `FeatureBuilder`; ``feature_names_`` lists the columns):
   ``[x_k, xdot_k, s_{r_1}(x)_k .. s_{r_n}(x)_k, (stop ops of xdot), x_{k-1} .. x_{k-L}, extra_k, (extra dots)]``

   * stop operators: thresholds ``thresholds_`` (= ``features_.banks_["x"].thresholds_``, r_i = i/(n+1) max|x|);
     play state p (initially 0), per sample p <- min(max(p, x_k - r), x_k + r), s = min(max(x_k - p, -r), r);
     with ``stop_inputs`` containing "xdot", a second bank acts on xdot (thresholds from max|xdot|); every
     bank's thresholds times ``stop_range`` (default 1: r_i = i/(n+1) stop_range max|input|);
   * ``derivative_``: "backward": d_k = (x_k - x_{k-1})/dt (x_{-1} = x_0); "filtered": y_k = a y_{k-1} +
     (1-a) d_k with a = ``filter_pole_`` = exp(-2 pi f_c dt), y_{-1} = 0; "none"; ``dt_`` is the sample time;
   * ``lags_`` past samples of x (initially x_0); extra channels as given (``extra_names_``).
2. Standardisation: z = (F - ``x_mean_``) / ``x_scale_``.
3. LS-SVM (``regressor_``, an `LSSVR`; ``kernel_``, ``gamma_``, ``sigma2_``, ``degree_``, ``coef0_``):
   primal: f = z @ ``coef_`` + ``b_``; otherwise f = sum_j ``alpha_[j]`` K(z, ``support_vectors_[j]``) + ``b_``,
   K(z, s) = exp(-||z - s||^2 / (2 sigma2)) (rbf), z's (linear), (z's + coef0)^degree (poly). For Nystrom,
   ``support_vectors_`` are the prototypes and ``alpha_`` = ``projection_`` @ ``coef_``.
4. Output: v = ``y_mean_`` + ``y_scale_`` * f, then clamped to ``output_clip_`` = [lo, hi] (the training range of
   v, widened by ``clip_margin`` of its span) when ``clip_output``; ``output_clip_`` is None otherwise.

Streaming: ``reset()``, then per sample ``step(x_k)`` = ``peek(x_k)`` (the prediction from the committed memory,
no state change; repeatable, e.g. by a master probing inputs) + ``commit()``. ``get_state``/``set_state`` hold the
committed memory only (`FeatureBuilder.get_state`'s format). Batch ``predict(exact=True)`` and streaming share
the row evaluator (fitted arrays as they are, preallocated buffers), so they agree bit for bit.

Training ranges: ``x_range_``, ``v_range_``, ``extra_range_`` ((m, 2)). Predicting or stepping with x (or extra)
outside them warns once per model (`OutOfRangeWarning`).

Fast path and hyperparameters (``solver="auto"``): linear kernel -> primal O(N d^2) solve and tuning on all rows;
RBF/poly with N <= ``max_dual_samples`` -> exact dual; larger N -> Nystrom with ``n_components`` (default
min(N, 1000)) prototypes. With ``tune=True``, kernel models are tuned (`tuning.tune`, exact dual with the
closed-form cost) on every k-th training row, k = ceil(N / ``tune_max_samples``) (default 1000 rows), then
refitted on all rows with the chosen solver; the choice is in ``solver_`` and ``tuning_``. Linear models are
tuned on all rows (primal costs are O(N d) per evaluation). Default cost: 10-fold CV with contiguous time blocks
(``cost="cv"``, ``folds=10``, ``blocked=True``): LS-SVMlab's random folds would put neighbouring, nearly equal
samples of a 1 kHz record on both sides of a fold and reward overfitting.

``max_train_samples`` (default None: all rows) caps the rows the final fit uses: features are computed on the
full records (so the hysteresis memory is exact), then every k-th row is kept, k = ceil(N / max_train_samples).

Training on several records: pass lists of arrays for x, v (and extra); each record starts from the initial
state, so no hysteresis memory leaks between records.
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from .features import FeatureBuilder, _check_series, check_dt
from .lssvr import LSSVR, BaseEstimator, blas_single_thread
from .modelfile import load_model, save_model

KIND = "InverseHysteresisModel"


class OutOfRangeWarning(UserWarning):
    """Inputs outside the training range: the model extrapolates."""


def _segments(a, name):
    return list(a) if isinstance(a, (list, tuple)) else [a]


class InverseHysteresisModel(BaseEstimator):
    """Inverse hysteresis model; see the module docstring for the full algebra and attributes.

    A scikit-learn style estimator: every hyper-parameter is a keyword-only argument stored unchanged as an
    attribute of the same name, so ``get_params``/``set_params``/``repr`` (and `save`) derive the parameter list
    from this signature: a new parameter needs no second list.
    """

    def __init__(self, *, n_operators=100, kernel="rbf", derivative="backward", lags=0, tune=True, gamma=1.0,
                 sigma2=None, degree=3, coef0=1.0, solver="auto", n_components=None, max_dual_samples=3000,
                 prototypes="renyi", derivative_cutoff_hz=None, stop_inputs=("x",), extra_derivative=False,
                 extra_names=None, cost="cv", folds=10, blocked=True, tune_method="csa+simplex",
                 tune_max_samples=1000, max_train_samples=None, standardize=True, clip_output=True,
                 clip_margin=0.0, stop_range=1.0, random_state=None, verbose=False):
        self.n_operators = n_operators
        self.kernel = kernel
        self.derivative = derivative
        self.lags = lags
        self.tune = tune
        self.gamma = gamma
        self.sigma2 = sigma2
        self.degree = degree
        self.coef0 = coef0
        self.solver = solver
        self.n_components = n_components
        self.max_dual_samples = max_dual_samples
        self.prototypes = prototypes
        self.derivative_cutoff_hz = derivative_cutoff_hz
        self.stop_inputs = stop_inputs
        self.extra_derivative = extra_derivative
        self.extra_names = extra_names
        self.cost = cost
        self.folds = folds
        self.blocked = blocked
        self.tune_method = tune_method
        self.tune_max_samples = tune_max_samples
        self.max_train_samples = max_train_samples
        self.standardize = standardize
        self.clip_output = clip_output
        self.clip_margin = clip_margin
        self.stop_range = stop_range
        self.random_state = random_state
        self.verbose = verbose

    # ------------------------------------------------------------------ input handling
    def _prepare(self, x, v, dt, extra, fitting):
        xs = _segments(x, "x")
        if not xs:
            raise ValueError("x is empty")
        xs = [_check_series(s, "x") for s in xs]
        vs = None
        if v is not None:
            vs = _segments(v, "v")
            if len(vs) != len(xs):
                raise ValueError(f"v has {len(vs)} records but x has {len(xs)}")
            vs = [_check_series(b, "v", a.shape[0]) for a, b in zip(xs, vs)]
        if extra is None:
            es = [None] * len(xs)
        else:
            es = _segments(extra, "extra")
            if len(es) != len(xs):
                raise ValueError(f"extra has {len(es)} records but x has {len(xs)}")
            es = [_check_series(np.asarray(e, float).reshape(len(e), -1) if np.ndim(e) == 1 else e, "extra",
                                a.shape[0], ndim=2) for a, e in zip(xs, es)]
        if not fitting:
            m = self.features_.n_extra_
            if m and es[0] is None:
                raise ValueError(f"extra is required: the model was trained with {m} extra channel(s) "
                                 f"{self.extra_names_}")
            if not m and es[0] is not None:
                raise ValueError("extra given but the model was trained without extra channels")
            if m and es[0].shape[1] != m:
                raise ValueError(f"extra has {es[0].shape[1]} channels, the model expects {m}")
        dts = dt if isinstance(dt, (list, tuple)) else [dt] * len(xs)
        if len(dts) != len(xs):
            raise ValueError(f"dt has {len(dts)} entries but x has {len(xs)} records")
        hs = [check_dt(d, a.shape[0]) for d, a in zip(dts, xs)]
        h = hs[0]
        if any(abs(hh - h) > 1e-9 * h for hh in hs):
            raise ValueError("dt: records have different sample times")
        if not fitting and abs(h - self.dt_) > 1e-9 * self.dt_:
            raise ValueError(f"dt = {h} s differs from the training sample time {self.dt_} s (the derivative "
                             f"filter and lags are tied to it; resample the input)")
        return xs, vs, es, h

    # ------------------------------------------------------------------ fit
    def fit(self, x, v, dt, extra=None):
        """Fit on one record (arrays) or several (lists of arrays); ``dt`` is the sample time or a time vector."""
        if v is None:
            raise ValueError("v (the command time series) is required")
        for name in ("tune_max_samples", "max_train_samples"):
            cap = getattr(self, name)
            if cap is not None and (isinstance(cap, bool) or not isinstance(cap, (int, np.integer)) or cap < 2):
                raise ValueError(f"{name} must be an integer >= 2 or None, got {cap!r}")
        if not (isinstance(self.clip_margin, (int, float)) and math.isfinite(self.clip_margin)
                and self.clip_margin >= 0):
            raise ValueError(f"clip_margin must be a finite number >= 0, got {self.clip_margin!r}")
        sr = self.stop_range
        if isinstance(sr, bool) or not isinstance(sr, (int, float)) or not (0.0 < sr <= 1.0):
            raise ValueError(f"stop_range must be a number in (0, 1], got {sr!r}")
        xs, vs, es, h = self._prepare(x, v, dt, extra, fitting=True)
        if sum(s.shape[0] for s in xs) < 2:
            raise ValueError("x has only 1 sample; need at least 2 (n_samples = 1)")
        fb = FeatureBuilder(self.n_operators, self.derivative, self.derivative_cutoff_hz, self.lags,
                            tuple(self.stop_inputs), self.extra_derivative, self.extra_names)
        fb.fit(xs, es, h)
        if sr != 1.0:      # thresholds over the lowest part of the input's range only (e.g. a valve's small play)
            for bank in fb.banks_.values():
                bank.set_thresholds(bank.thresholds_ * float(sr))
        F = np.vstack([fb.transform(a, e) for a, e in zip(xs, es)])
        V = np.concatenate(vs)
        spread = F.max(axis=0) - F.min(axis=0)
        const = np.flatnonzero(spread <= 1e-12 * np.maximum(1.0, np.abs(F).max(axis=0)))
        if const.size:
            raise ValueError(f"feature column {fb.columns_[const[0]]!r} is constant over the training data "
                             f"(check x/extra, or reduce lags/n_operators)")
        self.features_ = fb
        self.n_train_rows_ = F.shape[0]
        self.x_range_ = (float(min(a.min() for a in xs)), float(max(a.max() for a in xs)))
        self.v_range_ = (float(V.min()), float(V.max()))
        cap = self.max_train_samples
        if cap is not None and F.shape[0] > cap:
            keep = np.arange(0, F.shape[0], math.ceil(F.shape[0] / cap))
            F, V = F[keep], V[keep]
        N, d = F.shape
        sigma2 = float(d) if self.sigma2 is None else self.sigma2
        est = LSSVR(kernel=self.kernel, gamma=self.gamma, sigma2=sigma2, degree=self.degree, coef0=self.coef0,
                    solver=self.solver, n_components=self.n_components, standardize=self.standardize,
                    random_state=self.random_state, prototypes=self.prototypes,
                    max_dual_samples=self.max_dual_samples)
        est._check_params()
        self.tuning_ = None
        if self.tune:
            from .tuning import tune as tune_fn
            solver = est._choose_solver(N)
            if solver == "primal":
                rows = np.arange(N)
            else:
                rows = np.arange(0, N, max(1, math.ceil(N / (self.tune_max_samples or N))))
            probe = est.__class__(**{**est.get_params(), "solver": "primal" if solver == "primal" else "dual"})
            _, hist = tune_fn(probe, F[rows], V[rows], cost=self.cost, folds=self.folds,
                                  blocked=self.blocked, method=self.tune_method, random_state=self.random_state,
                                  refit=False, verbose=self.verbose)
            est.set_params(**hist["best_params"])
            self.tuning_ = {"cost": self.cost, "best_cost": float(hist["best_cost"]),
                            "n_evaluations": int(len(hist["history"])), "gamma": float(est.gamma),
                            "sigma2": float(est.sigma2), "coef0": float(est.coef0), "n_rows": int(rows.size)}
            self.tuning_history_ = hist
        est.fit(F, V)
        self.regressor_ = est
        if fb.n_extra_:
            E = np.vstack(es)
            self.extra_range_ = np.column_stack([E.min(axis=0), E.max(axis=0)])
        else:
            self.extra_range_ = np.zeros((0, 2))
        if self.clip_output:
            span = self.v_range_[1] - self.v_range_[0]
            m = float(self.clip_margin) * span
            self.output_clip_ = (self.v_range_[0] - m, self.v_range_[1] + m)
        else:
            self.output_clip_ = None
        bad = self._not_finite()
        if bad:
            raise ValueError(f"the fitted model is not usable: {bad} (values too large for doubles? |x| up to "
                             f"{max(abs(v) for v in self.x_range_):.3g}, |v| up to "
                             f"{max(abs(v) for v in self.v_range_):.3g})")
        self._post_fit()
        return self

    def _not_finite(self) -> str | None:
        """What of the fitted model is not a finite number (or a sample time that is not > 0), or None."""
        r, fb = self.regressor_, self.features_
        if not (isinstance(fb.dt_, (int, float)) and math.isfinite(fb.dt_) and fb.dt_ > 0):
            return f"sample time dt = {fb.dt_!r} (must be a finite number > 0)"
        for attr in ("x_mean_", "x_scale_", "y_mean_", "y_scale_", "b_", "coef_", "alpha_", "support_vectors_",
                     "projection_"):
            a = getattr(r, attr, None)
            if a is not None and not np.all(np.isfinite(a)):
                return f"{attr.rstrip('_')} is not finite"
        for name, bank in fb.banks_.items():
            if not np.all(np.isfinite(bank.thresholds_)):
                return f"thresholds_{name} are not finite"
        if not all(math.isfinite(v) for v in (*self.x_range_, *self.v_range_)):
            return "the training ranges are not finite"
        return None

    def _post_fit(self):
        r = self.regressor_
        self._range_warned = False
        self._sv_sq = (np.einsum("ij,ij->i", r.support_vectors_, r.support_vectors_)
                       if r.solver_ != "primal" else None)
        self._f_row = _row_evaluator(self)
        tol = 1e-9 * max(1.0, self.x_range_[1] - self.x_range_[0])
        self._x_lo, self._x_hi = self.x_range_[0] - tol, self.x_range_[1] + tol
        self._stream = _Stream(self)
        self.reset()

    def __getstate__(self):
        # the streaming evaluator holds closures and scratch buffers: rebuilt on unpickling/copying (process
        # pools, Dask workers, deepcopy), with the committed streaming state carried over
        d = self.__dict__.copy()
        stream = d.pop("_stream", None)
        d.pop("_f_row", None)
        if stream is not None:
            d["_stream_state"] = stream.get_state()
        return d

    def __setstate__(self, d):
        d = dict(d)
        state = d.pop("_stream_state", None)
        self.__dict__.update(d)
        if state is not None:
            warned = self._range_warned
            self._post_fit()
            self._range_warned = warned
            self._stream.set_state(state)

    # ------------------------------------------------------------------ public fitted pieces
    def _check_fitted(self):
        if not hasattr(self, "regressor_"):
            raise RuntimeError("InverseHysteresisModel is not fitted: call fit() or load() first")

    dt_ = property(lambda self: self.features_.dt_)
    filter_pole_ = property(lambda self: self.features_.filter_pole_)
    derivative_ = property(lambda self: self.features_.derivative)
    lags_ = property(lambda self: self.features_.lags)
    feature_names_ = property(lambda self: list(self.features_.columns_))
    extra_names_ = property(lambda self: list(self.features_.extra_names_))
    thresholds_ = property(lambda self: self.features_.banks_["x"].thresholds_ if "x" in self.features_.banks_
                           else np.zeros(0))
    x_mean_ = property(lambda self: self.regressor_.x_mean_)
    x_scale_ = property(lambda self: self.regressor_.x_scale_)
    y_mean_ = property(lambda self: float(self.regressor_.y_mean_[0]))
    y_scale_ = property(lambda self: float(self.regressor_.y_scale_[0]))
    kernel_ = property(lambda self: self.regressor_.kernel)
    gamma_ = property(lambda self: float(self.regressor_.gamma))
    sigma2_ = property(lambda self: float(self.regressor_.sigma2))
    degree_ = property(lambda self: int(self.regressor_.degree))
    coef0_ = property(lambda self: float(self.regressor_.coef0))
    solver_ = property(lambda self: self.regressor_.solver_)
    b_ = property(lambda self: float(self.regressor_.b_))
    coef_ = property(lambda self: getattr(self.regressor_, "coef_", None))
    alpha_ = property(lambda self: getattr(self.regressor_, "alpha_", None))
    support_vectors_ = property(lambda self: getattr(self.regressor_, "support_vectors_", None))
    projection_ = property(lambda self: getattr(self.regressor_, "projection_", None))

    # ``_f_row(Fk) -> v`` (one feature row -> clipped command) is built by `_row_evaluator` at fit/load; batch
    # ``predict(exact=True)`` and streaming `peek`/`step` both call it, so they agree bit for bit.

    def _warn_range(self, lo, hi, what):
        if self._range_warned:
            return
        self._range_warned = True
        warnings.warn(f"{what} outside the training range: the inverse model extrapolates (warned once per "
                      f"model)", OutOfRangeWarning, stacklevel=3)

    def _check_range(self, x, e):
        if self._range_warned:
            return
        tol = 1e-9 * max(1.0, self.x_range_[1] - self.x_range_[0])
        if np.min(x) < self.x_range_[0] - tol or np.max(x) > self.x_range_[1] + tol:
            self._warn_range(None, None, f"x (training range [{self.x_range_[0]:.6g}, {self.x_range_[1]:.6g}])")
        elif e is not None and self.extra_range_.size and (
                np.any(np.min(e, axis=0) < self.extra_range_[:, 0] - tol)
                or np.any(np.max(e, axis=0) > self.extra_range_[:, 1] + tol)):
            self._warn_range(None, None, "extra")

    # ------------------------------------------------------------------ batch / streaming prediction
    def transform_features(self, x, dt, extra=None) -> np.ndarray:
        """The raw feature matrix of one record (from the initial state)."""
        self._check_fitted()
        xs, _, es, _ = self._prepare(x, None, dt, extra, fitting=False)
        return np.vstack([self.features_.transform(a, e) for a, e in zip(xs, es)])

    def predict(self, x, dt, extra=None, exact=True) -> np.ndarray | list[np.ndarray]:
        """Valve command for the record(s) x, each from the initial state (the streaming state is untouched).

        ``exact=True`` evaluates row by row with the code `step` uses (bit-identical to streaming);
        ``exact=False`` uses blocked matrix products (faster for kernel models; equal to round-off).
        """
        self._check_fitted()
        xs, _, es, _ = self._prepare(x, None, dt, extra, fitting=False)
        outs = []
        for a, e in zip(xs, es):
            self._check_range(a, e)
            F = self.features_.transform(a, e)
            if exact:
                with blas_single_thread():
                    outs.append(np.array([self._f_row(F[k]) for k in range(F.shape[0])]))
            else:
                v = self.regressor_.predict(F)
                if self.output_clip_ is not None:
                    v = np.clip(v, *self.output_clip_)
                outs.append(v)
        return outs[0] if len(outs) == 1 and not isinstance(x, (list, tuple)) else outs

    def reset(self) -> None:
        """Back to the initial state (virgin stop operators, lags = first sample)."""
        self._check_fitted()
        self.features_.reset()
        self._stream.reset()

    def peek(self, x_k: float, extra_k=None) -> float:
        """The prediction for sample ``x_k`` from the committed memory, without changing it.

        ``commit()`` then makes that sample part of the memory; another ``peek`` before it replaces the pending
        sample. ``peek`` + ``commit`` is `step`.
        """
        x_k = float(x_k)
        if self._stream.n_extra:
            extra_k = self._check_extra(extra_k)
            if not math.isfinite(x_k):
                raise ValueError("x_k / extra_k must be finite")
            if not self._range_warned:
                self._check_range(np.array([x_k]), extra_k[None, :])
        else:
            if not math.isfinite(x_k):
                raise ValueError("x_k / extra_k must be finite")
            if not self._range_warned and not (self._x_lo <= x_k <= self._x_hi):
                self._check_range(np.array([x_k]), None)
        return self._stream.peek(x_k, extra_k)

    def commit(self) -> None:
        """Make the sample of the last `peek` part of the memory (the next prediction is for sample k + 1)."""
        self._stream.commit()

    def step(self, x_k: float, extra_k=None) -> float:
        """One sample of the streaming form; equals ``predict`` of the whole record bit for bit."""
        v = self.peek(x_k, extra_k)
        self._stream.commit()
        return v

    def _check_extra(self, extra_k):
        m = self._stream.n_extra
        if extra_k is None:
            raise ValueError(f"extra_k is required ({m} channel(s): {self.extra_names_})")
        extra_k = np.asarray(extra_k, dtype=float).reshape(-1)
        if extra_k.shape[0] != m:
            raise ValueError(f"extra_k has {extra_k.shape[0]} values, the model expects {m}")
        if not np.all(np.isfinite(extra_k)):
            raise ValueError("x_k / extra_k must be finite")
        return extra_k

    def get_state(self):
        """The committed streaming state (a pending `peek` is not part of it), in `FeatureBuilder`'s format."""
        return self._stream.get_state()

    def set_state(self, state):
        """Restore a `get_state` result; drops a pending `peek`."""
        self._stream.set_state(state)

    # ------------------------------------------------------------------ files
    def save(self, path):
        """Write the model file (format in `modelfile`); atomic."""
        self._check_fitted()
        r, fb = self.regressor_, self.features_
        arrays = {"x_mean": r.x_mean_, "x_scale": r.x_scale_, "y_mean": r.y_mean_, "y_scale": r.y_scale_,
                  "b": np.atleast_1d(r.b_)}
        for name, bank in fb.banks_.items():
            arrays[f"thresholds_{name}"] = bank.thresholds_
        for attr, key in (("coef_", "coef"), ("alpha_", "alpha"), ("support_vectors_", "support_vectors"),
                          ("projection_", "projection")):
            if hasattr(r, attr):
                arrays[key] = getattr(r, attr)
        if self.extra_range_.size:
            arrays["extra_range"] = self.extra_range_
        params = self.get_params(deep=False)
        params["stop_inputs"] = list(params["stop_inputs"])
        params["extra_names"] = None if params["extra_names"] is None else list(params["extra_names"])
        model = {
            "params": params,
            "feature_spec": {"columns": fb.columns_, "dt": fb.dt_, "derivative": fb.derivative,
                             "derivative_cutoff_hz": fb.derivative_cutoff_hz, "filter_pole": fb.filter_pole_,
                             "lags": fb.lags, "stop_inputs": list(fb.banks_), "n_operators": fb.n_operators,
                             "n_extra": fb.n_extra_, "extra_names": fb.extra_names_,
                             "extra_derivative": bool(fb.extra_derivative)},
            "lssvr": {"kernel": r.kernel, "gamma": float(r.gamma), "sigma2": float(r.sigma2),
                      "degree": int(r.degree), "coef0": float(r.coef0), "solver": r.solver_,
                      "standardize": bool(r.standardize), "n_features": int(r.n_features_in_),
                      "n_support": int(r.support_vectors_.shape[0]) if hasattr(r, "support_vectors_") else 0},
            "ranges": {"x": list(self.x_range_), "v": list(self.v_range_),
                       "extra": self.extra_range_.tolist(),
                       "output_clip": None if self.output_clip_ is None else list(self.output_clip_)},
            "tuning": self.tuning_,
        }
        return save_model(path, KIND, model, arrays)

    @classmethod
    def load(cls, path) -> "InverseHysteresisModel":
        """Read a model file written by `save` (verified; see `modelfile` for the errors)."""
        meta, arr = load_model(path, kind=KIND)
        try:
            m = meta["model"]
            params = dict(m["params"])
            params["stop_inputs"] = tuple(params["stop_inputs"])
            self = cls(**params)
            fs, ls, rg = m["feature_spec"], m["lssvr"], m["ranges"]
            fb = FeatureBuilder(fs["n_operators"], fs["derivative"], fs["derivative_cutoff_hz"], fs["lags"],
                                tuple(fs["stop_inputs"]), fs["extra_derivative"], fs["extra_names"])
            fb.set_fitted(fs["dt"], fs["filter_pole"], fs["stop_inputs"],
                          {n: arr[f"thresholds_{n}"] for n in fs["stop_inputs"]}, fs["n_extra"], fs["extra_names"])
            if fb.columns_ != fs["columns"]:
                raise ValueError("feature columns do not match the feature spec")
            r = LSSVR(kernel=ls["kernel"], gamma=ls["gamma"], sigma2=ls["sigma2"], degree=ls["degree"],
                      coef0=ls["coef0"], solver=ls["solver"], standardize=ls["standardize"])
            r._check_params()
            d = int(ls["n_features"])
            r.n_features_in_ = d
            r.solver_ = ls["solver"]
            r._y_1d = True
            r.x_mean_, r.x_scale_ = arr["x_mean"], arr["x_scale"]
            r.y_mean_, r.y_scale_ = arr["y_mean"], arr["y_scale"]
            r.b_ = float(arr["b"][0])
            for attr, key in (("coef_", "coef"), ("alpha_", "alpha"), ("support_vectors_", "support_vectors"),
                              ("projection_", "projection")):
                if key in arr:
                    setattr(r, attr, arr[key])
            shapes_ok = (r.x_mean_.shape == (d,) and r.x_scale_.shape == (d,) and d == len(fb.columns_)
                         and np.all(r.x_scale_ > 0) and r.y_scale_.shape == (1,))
            if r.solver_ == "primal":
                shapes_ok &= getattr(r, "coef_", np.zeros(0)).shape == (d,)
            else:
                sv, al = getattr(r, "support_vectors_", None), getattr(r, "alpha_", None)
                shapes_ok &= sv is not None and al is not None and sv.ndim == 2 and sv.shape[1] == d \
                    and al.shape == (sv.shape[0],)
            if not shapes_ok:
                raise ValueError("array shapes are inconsistent with the feature spec")
            self.features_ = fb
            self.regressor_ = r
            self.x_range_ = tuple(float(v) for v in rg["x"])
            self.v_range_ = tuple(float(v) for v in rg["v"])
            self.extra_range_ = arr.get("extra_range", np.zeros((0, 2)))
            self.output_clip_ = None if rg["output_clip"] is None else tuple(float(v) for v in rg["output_clip"])
            self.tuning_ = m.get("tuning")
            bad = self._not_finite()
            if bad:
                raise ValueError(bad)
        except (KeyError, TypeError) as exc:
            raise ValueError(f"model file {path}: incomplete or incompatible model description ({exc!r})") from None
        except ValueError as exc:
            if str(exc).startswith("model file"):
                raise
            raise ValueError(f"model file {path}: {exc}") from None
        self._post_fit()
        return self


# ---------------------------------------------------------------------- streaming hot path
def _row_evaluator(model):
    """``f(Fk) -> v`` for one feature row with preallocated buffers, shared by `predict(exact=True)` and `peek`.

    The algebra is the module docstring's, in the same float operations as `LSSVR` (z = (F - mean) / scale,
    then the primal dot product or the kernel row); only the temporaries are preallocated. The returned
    function is not reentrant (one model, one thread).
    """
    r = model.regressor_
    mean, scale = r.x_mean_, r.x_scale_      # the fitted arrays as they are (same layout -> same BLAS path, bits)
    b, y_mean, y_scale = float(r.b_), float(r.y_mean_[0]), float(r.y_scale_[0])
    clip = model.output_clip_
    lo, hi = (-math.inf, math.inf) if clip is None else (float(clip[0]), float(clip[1]))
    z = np.empty(mean.shape[0])
    sub, div, dot = np.subtract, np.divide, np.dot
    if r.solver_ == "primal":
        coef = r.coef_

        def f_row(Fk):
            sub(Fk, mean, out=z)
            div(z, scale, out=z)
            v = y_mean + y_scale * (float(dot(z, coef)) + b)
            return float(min(max(v, lo), hi)) if clip is not None else float(v)
        return f_row
    sv, alpha, sv_sq = r.support_vectors_, r.alpha_, model._sv_sq
    g = np.empty(sv.shape[0])
    k = np.empty(sv.shape[0])
    kernel, coef0, degree = r.kernel, r.coef0, r.degree
    neg_half_over_s2 = -0.5 / r.sigma2
    matmul, mul, add, maximum, exp = np.matmul, np.multiply, np.add, np.maximum, np.exp

    def f_row(Fk):
        sub(Fk, mean, out=z)
        div(z, scale, out=z)
        matmul(sv, z, out=g)
        if kernel == "rbf":
            mul(g, 2.0, out=k)                       # d2 = |s|^2 - 2 s.z + |z|^2, as LSSVR evaluates it
            sub(sv_sq, k, out=k)
            add(k, float(dot(z, z)), out=k)
            maximum(k, 0.0, out=k)
            mul(k, neg_half_over_s2, out=k)
            exp(k, out=k)
            kk = k
        elif kernel == "linear":
            kk = g
        else:
            kk = (g + coef0) ** degree
        v = y_mean + y_scale * (float(dot(kk, alpha)) + b)
        return float(min(max(v, lo), hi)) if clip is not None else float(v)
    return f_row


class _Stream:
    """The model's streaming form: the feature builder's one streaming form (`features.FeatureStream`: committed
    memory, pending sample) followed by the row evaluator; its state is `FeatureStream`'s."""

    def __init__(self, model):
        self.features = model.features_.stream()
        self.f_row = model._f_row
        self.n_extra = self.features.n_extra

    def reset(self):
        self.features.reset()

    def peek(self, x_k, extra_k):
        return self.f_row(self.features.peek(x_k, extra_k))

    def commit(self):
        self.features.commit()

    def get_state(self):
        return self.features.get_state()

    def set_state(self, state):
        self.features.set_state(state)
