"""Which of lab25kn's hysteretic elements the hybrid feed-forward leaves as error: the same controller configuration
on copies of the parameter set with one element removed (issue 12, part 4 diagnosis).

    .venv/bin/python benchmarks/bench_hybrid_plant_ablation.py [--out DIR] [--ff-variant NAME] [--kp 1 --ki 10]
        [--only NAME,...]

Benchmark case 1, El Centro x 0.4, `lssvm+fb` with the feed-forward variant and PI gains given (default: what the
automatic pipeline `--ff-variant auto-loop --fb-kp auto` chose on lab25kn, stopxdot10-lags160-bl, kp 1, ki 10),
training level and band "auto". Each copy is retrained on its own rig (the feed-forward learns the plant it
drives), the gains stay fixed so that only the plant differs. The copies are written to the output folder; the
shipped sets are not changed. Rows: the set as shipped; valve play off (valve_hysteresis = 0); valve threshold off;
both off; seal friction off (F_c = F_s = c_seal = 0); all four off; and the `linear` and `nonlinear` variants of
the same set. Columns: J2, the noise floor, J2 above it, J_actuator (J2 of the noise-free actuator displacement),
J4, and the spectrum of the noise-free error x - x_t split into bands (each band's share of J_actuator, %; their
squares add up to J_actuator^2). A second table tells what shape the error has (`residuals`): what is left of
J_actuator after a least-squares causal FIR (29 ms) of the target x_t and its velocity v, then with the same FIR of
a smooth sign of v (what the seal friction follows: it reverses at the velocity's zero crossings) or of a stop
operator of v with the valve play's half-width (it reverses at the velocity trend's reversals) added. It is fitted
on the evaluated record: a diagnosis of the error, not a controller. Timings are wall-clock and upper bounds under
load (the table prints the load).
"""
from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

import numpy as np

#: (label, parameter overrides, variant); None: the shipped set
COPIES = (
    ("as shipped", None, "hysteretic"),
    ("valve play off", {"valve_hysteresis": 0.0}, "hysteretic"),
    ("valve threshold off", {"valve_threshold": 0.0}, "hysteretic"),
    ("valve play + threshold off", {"valve_hysteresis": 0.0, "valve_threshold": 0.0}, "hysteretic"),
    ("seal friction off", {"F_c": 0.0, "F_s": 0.0, "c_seal": 0.0}, "hysteretic"),
    ("valve and friction off", {"valve_hysteresis": 0.0, "valve_threshold": 0.0, "F_c": 0.0, "F_s": 0.0,
                                "c_seal": 0.0}, "hysteretic"),
    ("linear variant", None, "linear"),
    ("nonlinear variant", None, "nonlinear"),
)
BANDS = ((0.0, 2.0), (2.0, 6.0), (6.0, 20.0), (20.0, 60.0), (60.0, None))


def band_shares(e: np.ndarray, ref: np.ndarray, fs: float) -> list[float]:
    """100 std(e restricted to each band of `BANDS`) / std(ref) (Parseval on the mean-free FFT)."""
    E = np.abs(np.fft.rfft(e - np.mean(e))) ** 2
    f = np.fft.rfftfreq(e.size, 1 / fs)
    scale = 100 * np.std(e) / np.std(ref) / math.sqrt(np.sum(E))
    return [scale * math.sqrt(np.sum(E[(f >= lo) & (f < (np.inf if hi is None else hi))])) for lo, hi in BANDS]


def _stop(sig: np.ndarray, r: float) -> np.ndarray:
    p, out = 0.0, np.empty_like(sig)
    for k, s in enumerate(sig.tolist()):
        p = min(max(p, s - r), s + r)
        out[k] = (s - p) / r
    return out


#: FIR length (taps at fs / DECIMATE) of `residuals`, the smooth sign's velocity scale (the plant's v_s) and the
#: stop operator's threshold (lab25kn's play half-width valve_hysteresis/2 * k_q/A = 2.1 mm/s)
FIR_TAPS, DECIMATE, SIGN_V, PLAY_V = 120, 4, 1e-3, 2.1e-3


def residuals(x_t: np.ndarray, x_act: np.ndarray, fs: float) -> list[float]:
    """100 std(residual) / std(x_t) of x_act - x_t after least squares on causal FIRs of [x_t, v], then of
    [x_t, v, sign(v)], [x_t, v, stop(v)], [x_t, v, sign(v), stop(v)]; v: x_t's derivative, 30 Hz low-pass."""
    import scipy.signal

    sos = scipy.signal.butter(2, 30.0, fs=fs, output="sos")
    v = scipy.signal.sosfilt(sos, np.gradient(x_t) * fs)
    e = (x_act - x_t)[::DECIMATE]

    def fir(sig):
        s = sig[::DECIMATE]
        return np.column_stack([np.r_[np.zeros(j), s[:s.size - j]] for j in range(FIR_TAPS)])

    lin = [fir(x_t / np.std(x_t)), fir(v / np.std(v))]
    sign, stop = fir(np.tanh(v / SIGN_V)), fir(_stop(v, PLAY_V))
    out = []
    for cols in (lin, [*lin, sign], [*lin, stop], [*lin, sign, stop]):
        X = np.column_stack([*cols, np.ones(e.size)])
        res = e - X @ np.linalg.lstsq(X, e, rcond=None)[0]
        out.append(100 * float(np.std(res)) / float(np.std(x_t)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=None, help="keep the copies and runs here (default: a temporary folder)")
    ap.add_argument("--ff-variant", default="stopxdot10-lags160-bl")
    ap.add_argument("--kp", type=float, default=1.0)
    ap.add_argument("--ki", type=float, default=10.0)
    ap.add_argument("--only", default=None, help="labels of COPIES to run, comma-separated (default all)")
    args = ap.parse_args(argv)
    from lsffc_cosim.hybrid.run import run_hybrid
    from lsffc_cosim.plant.params import write_copy

    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench-ablation-")
        out = Path(tmp.name)
    else:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
    only = None if args.only is None else set(args.only.split(","))
    rows, shapes = [], []
    for i, (label, overrides, variant) in enumerate(COPIES):
        if only is not None and label not in only:
            continue
        plant = "lab25kn" if overrides is None else str(write_copy(
            "lab25kn", out, overrides, "lab25kn-" + label.replace(" ", "-").replace("+", "and"),
            f"diagnosis copy of lab25kn ({label})"))
        run_dir = out / f"run-{i:02d}"
        s = run_hybrid(structure="case1", record="elcentro", scale=0.4, controller="lssvm+fb", out_dir=run_dir,
                       progress=False, plant=plant, variant=variant, ff_variant=args.ff_variant,
                       training_rms="auto", training_band="auto", fb_kp=args.kp, fb_ki=args.ki)
        if not s.get("stable"):
            rows.append([label, variant, "unstable"])
            continue
        z = np.load(run_dir / "nominal.npz", allow_pickle=False)
        J, floor = s["J"], s["noise_floor_J2_pct"]
        above = math.sqrt(max(J["J2"] ** 2 - floor ** 2, 0.0))
        b = band_shares(z["x_act"] - z["x_t"], z["x_t"], s["setup"]["fs"])
        rows.append([label, variant, *(f"{v:.3f}" for v in (J["J2"], floor, above, s["J_actuator"]["J2"],
                                                           J["J4"])), *(f"{v:.2f}" for v in b)])
        shapes.append([label, variant, f"{s['J_actuator']['J2']:.3f}",
                       *(f"{v:.3f}" for v in residuals(z["x_t"], z["x_act"], s["setup"]["fs"]))])
        print("# " + " | ".join(rows[-1]) + " # " + " | ".join(shapes[-1][3:]), flush=True)
    heads = [f"{lo:g}-{hi:g} Hz" if hi else f"> {lo:g} Hz" for lo, hi in BANDS]
    print(f"\nload average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {args.ff_variant} + PI "
          f"(kp {args.kp:g}, ki {args.ki:g}), training auto, case 1, El Centro x 0.4")
    print("\n| lab25kn | variant | J2 | floor | above floor | J_actuator | J4 | " + " | ".join(heads) + " |")
    print("|---" * (7 + len(BANDS)) + "|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    print("\n| lab25kn | variant | J_actuator | after FIR of x_t, v | + sign(v) | + stop of v (play) | + both |")
    print("|---" * 7 + "|")
    for r in shapes:
        print("| " + " | ".join(r) + " |")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
