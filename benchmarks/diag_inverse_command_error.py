"""Why the stop operators do not beat the lags (issue 12): command error of the open-loop inverse on a plant.

    .venv/bin/python benchmarks/diag_inverse_command_error.py [--plant NAME|FILE] [--model 1|2|3]
        [--variants linear-lags5,linear-stopxdot-play-lags5,linear-fig4-lags5]

The model's training records and test sets (Table 2) run open loop through the plant FMU (the study's protocols
and voltage scale), each variant of `paper.numerical.VARIANTS` is fitted on the training records as in the study,
and its feed-forward command for each record's x_ref is compared with the protocol voltage that produced it:
mean and rms error (mV) and the rms by 30-degree bins of the protocol's phase (the command reverses, and crosses
the valve's play, at 90 / 270 deg; x reverses at 0 / 180 deg for the sines). Copies of a parameter set with one
element removed (e.g. ``valve_hysteresis`` = 0) given as ``--plant FILE`` separate the elements' shares
(docs/hysteretic-plant-notes.md). A diagnostic, not a selection: it reads the test sets.
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np


def main(argv=None) -> int:
    from lsffc_cosim.control.feedforward import planned_command
    from lsffc_cosim.paper.numerical import VARIANTS, Runner, StudyConfig, _fit_model, _scale_protocols
    from lsffc_cosim.plant.build import build_actuator_fmu
    from lsffc_cosim.plant.params import load_params

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", default="lab25kn-paper")
    ap.add_argument("--model", type=int, default=3)
    ap.add_argument("--variants", default="linear-lags5,linear-stopxdot-play-lags5,linear-fig4-lags5")
    args = ap.parse_args(argv)
    cfg = replace(StudyConfig(), plant=args.plant, plant_variant="hysteretic")
    cfg, scale, _ = _scale_protocols(cfg, load_params(args.plant))
    spec = cfg.models[args.model]
    runner = Runner(build_actuator_fmu(args.plant, fmi=2, variant="hysteretic"), cfg.dt)
    data = {n: runner.open_loop(cfg.protocols[n]) for n in (*spec.train, *spec.test)}
    bins = np.arange(0, 361, 30)
    print(f"{args.plant}, model {args.model} (train {list(spec.train)}, test {list(spec.test)}), voltage scale "
          f"{scale:g}; command error (mV): mean, rms, rms per 30 deg of the protocol phase")
    for var in args.variants.split(","):
        model = _fit_model(VARIANTS[var]["kwargs"], [(data[n][2], data[n][1]) for n in spec.train], cfg.dt, cfg.seed)
        for n in (*spec.train, *spec.test):
            p = cfg.protocols[n]
            t, v, x = data[n]
            u, _ = planned_command(model, x, cfg.dt, t=t)
            st = t >= p.skip_cycles * p.period
            e = (u - v)[st]
            ph = np.degrees((p.omega * t[st]) % (2 * np.pi))
            per_bin = [np.sqrt(np.mean(e[(ph >= a) & (ph < b)] ** 2)) for a, b in zip(bins[:-1], bins[1:])]
            print(f"  {var:27s} {'train' if n in spec.train else 'test '} Data #{n:2d}: mean {1e3 * np.mean(e):7.1f} "
                  f"rms {1e3 * np.sqrt(np.mean(e ** 2)):6.1f}; by phase:",
                  " ".join(f"{1e3 * b:5.0f}" for b in per_bin))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
