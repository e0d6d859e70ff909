"""`lsffc-cosim hybrid`: virtual real-time hybrid simulation on the vRTHS benchmark.

The numerical substructure (a 3-DOF building, Case 1 or 2 or your JSON with M, K, C, or your OpenSees model with
--structure opensees:FILE.py, linear or not) is co-simulated with the benchmark2020 actuator + specimen FMU behind
the benchmark's sensors, converters and one-sample force delay, at 4096 Hz, under a ground motion; the chosen
controller closes the loop. Writes DIR/summary.json
({"J": {"J1": ms, "J2": %, ..., "J9": %}, "stable_fraction": ..., "trials": [...]}), DIR/report.md with tracking,
floor and error plots, and with --trials N the J statistics over N perturbed plants (benchmark sigmas).

Controllers: none (unstable, as in the benchmark), sample (the benchmark's PI + phase lead), poly (3rd-order
polynomial extrapolation, tau = 24 ms; --poly-tau/--poly-spacing auto: identified on the rig), lssvm (LS-SVM
feed-forward trained on the rig's response to band-limited noise; --training-rms/--training-band auto: at the
level and in the band of the target predicted for the run), lssvm+fb (the same plus a PI feedback correction),
or FILE.fmu / module:Class with input x_t (or x_des) [and x_m] and output u.
"""
from __future__ import annotations

import argparse

from .options import add_output_arguments, seed


def register(subparsers) -> None:
    p = subparsers.add_parser("hybrid", help="virtual hybrid simulation on the vRTHS benchmark (J1-J9, robustness)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--structure", default="case1", metavar="case1|case2|shear_case1|FILE|opensees:FILE.py",
                   help="building: a benchmark case, a JSON file with M, K, C in SI units, or opensees:FILE.py, an "
                        "openseespy model file of the numerical substructure with INTERFACE and FLOORS (README, "
                        "examples/opensees/; needs the [opensees] extra) (default case1)")
    p.add_argument("--record", default="elcentro", metavar="elcentro|kobe|FILE",
                   help="ground motion: shipped record or a .csv (time s, accel m/s^2), PEER .AT2 or benchmark .mat "
                        "file (default elcentro)")
    p.add_argument("--scale", type=float, default=0.4, help="ground-motion scale factor (default 0.4)")
    p.add_argument("--controller", default="lssvm", metavar="none|sample|poly|lssvm|lssvm+fb|FILE",
                   help="tracking controller (default lssvm)")
    p.add_argument("--trials", type=int, default=0, help="number of perturbed-plant trials (default 0)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the sensor noise and of the trials (default 0)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address for the trials (default: local processes)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: CPU count)")
    p.add_argument("--duration", type=float, default=None, help="simulate only the first S seconds of the record")
    p.add_argument("--integrator", default=None, choices=["exact", "newmark", "cr", "alpha-os", "newmark-implicit"],
                   help="numerical-substructure integrator (default: exact, the ZOH state space, for matrices; "
                        "newmark for OpenSees). OpenSees runs newmark as NewmarkExplicit, alpha-os as AlphaOS and "
                        "newmark-implicit (OpenSees only) as Newmark 1/2 1/4 with Newton; it has no exact or cr")
    p.add_argument("--structure-fmu", action="store_true",
                   help="run the numerical substructure as its CasADi-generated FMU instead of the Python slave")
    p.add_argument("--training", default="bln", choices=["bln", "chirp"],
                   help="excitation the LS-SVM feed-forward is trained on (rig response, open loop): band-limited "
                        "noise or a chirp, 0.1-20 Hz, 60 s (default bln); never the test record")
    p.add_argument("--training-rms", type=_auto_or(1e-3, float), default=None, metavar="MM|auto",
                   help="rms of the training excitation in mm (default 3); auto: the level whose peak is the peak "
                        "of the target predicted from the structure model and the record before the run (train where "
                        "the test drives the rig: 3 mm of 0.1-20 Hz noise is the no-load speed of a 25 kN actuator)")
    p.add_argument("--training-band", type=_auto_or(1.0, float), default=None, metavar="HZ|auto",
                   help="upper edge of the training excitation in Hz (default 20); auto: 1.25 x the frequency below "
                        "which 99.99 %% of the predicted target's power lies")
    p.add_argument("--poly-tau", type=_auto_or(1e-3, float), default=None, metavar="MS|auto",
                   help="delay compensated by poly in ms (default 24, the benchmark plant's); auto: the rig's phase "
                        "delay on the training excitation, weighted by the predicted target's spectrum")
    p.add_argument("--poly-spacing", type=_auto_or(1, int), default=None, metavar="N|auto",
                   help="samples between the nodes of poly's polynomial (default 1: consecutive samples); wider nodes "
                        "keep the A/D quantum of the target out of the command but move the polynomial's largest gain "
                        "to fs/(2 N); auto: the best of 1, 2, 4, ..., 32 on a validation run under another record")
    p.add_argument("--fb-kp", type=_auto_or(1.0, float), default=None, metavar="KP|auto",
                   help="proportional gain of lssvm+fb's PI correction on x_t - x_m (default 0.5); auto: kp and ki "
                        "chosen together from a small grid on a validation run under another shipped record (kobe "
                        "for elcentro), never the evaluated one")
    p.add_argument("--fb-ki", type=_auto_or(1.0, float, auto=False), default=None, metavar="KI",
                   help="integral gain of lssvm+fb's PI correction in 1/s (default 20)")
    p.add_argument("--no-noise", action="store_true", help="switch the sensor noise off")
    p.add_argument("--partition", default="nominal", choices=["nominal", "actual"],
                   help="specimen stiffness taken out of the numerical part in perturbed trials: the nominal one "
                        "(default) or the trial's actual one")
    p.add_argument("--fastpath", action="store_true",
                   help="run the whole loop compiled (structure, sensors, converters, controller and plant in C; "
                        "bit-identical to the Python path for the same seed); refused with the reason when a piece "
                        "has no native form (e.g. --structure-fmu off is fine, a Python controller slave is not)")
    from ..hybrid.feedforward import FF_DEFAULT, FF_VARIANTS
    from .plant_options import add_plant_options

    add_plant_options(p, "benchmark2020", "linear", "actuator in place of the benchmark's transfer system "
                      "(inner loop on, x_ref in m from the controller)")
    p.add_argument("--ff-variant", default=FF_DEFAULT, choices=[*FF_VARIANTS, "auto", "auto-loop"],
                   metavar="|".join([*FF_VARIANTS, "auto", "auto-loop"]),
                   help=f"LS-SVM feed-forward variant of lssvm/lssvm+fb (default {FF_DEFAULT}; auto: fit all and keep "
                        "the lowest command error on a validation run of the rig; auto-loop: the lowest actuator J2 "
                        "of the hybrid loop under another shipped record; never the test record)")
    add_output_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_run)


def _auto_or(unit, kind, auto: bool = True):
    """argparse type: "auto" (if ``auto``), or a finite number >= 0 converted to SI by ``unit``."""
    import argparse

    def parse(text: str):
        if auto and text == "auto":
            return "auto"
        try:
            value = kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"not 'auto' or {what}: {text!r}" if auto else
                                             f"not {what}: {text!r}") from None
        if not value >= 0 or value in (float("inf"),):
            raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
        return value * unit if kind is float else value
    return parse


def _fb_options(args) -> dict:
    from ..errors import InputError

    if args.fb_kp == "auto":
        if args.fb_ki is not None:
            raise InputError("--fb-ki: not with --fb-kp auto (which chooses both gains)")
        return {"fb_gains": "auto"}
    return {k: v for k, v in (("fb_kp", args.fb_kp), ("fb_ki", args.fb_ki)) if v is not None}


def format_J(J: dict) -> str:
    """The benchmark criteria as one line (``hybrid`` and ``demo`` print the same)."""
    return ("J: " + ", ".join(f"{k}={'n/a' if v is None else format(v, '.3g')}" for k, v in J.items())
            + "  (J1 ms, J2-J9 %; n/a: not finite, e.g. a reference that is zero on the window)")


def check_scheduler(address: str, timeout: float = 5.0) -> None:
    """Refuse a Dask scheduler address that is malformed or where nothing listens, before any work."""
    import socket

    from ..errors import InputError

    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if scheme not in ("tcp", "tls") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"--scheduler {address!r}: expected tcp://HOST:PORT (or tls://HOST:PORT)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise InputError(f"--scheduler {address!r}: no Dask scheduler reachable there ({exc})") from None


def _run(args) -> int:
    from ..errors import InputError
    from ..hybrid.run import run_hybrid

    if args.trials < 0:
        raise InputError(f"--trials must be >= 0, got {args.trials}")
    if args.scheduler:
        check_scheduler(args.scheduler)
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"--duration must be > 0, got {args.duration}")
    s = run_hybrid(structure=args.structure, record=args.record, scale=args.scale, controller=args.controller,
                   trials=args.trials, seed=args.seed, scheduler=args.scheduler, out_dir=args.out,
                   progress=not args.quiet, duration=args.duration, integrator=args.integrator,
                   noise=not args.no_noise, workers=args.workers, partition_specimen=args.partition,
                   training=args.training, structure_fmu=args.structure_fmu, plant=args.plant,
                   variant=args.variant, ff_variant=args.ff_variant, training_rms=args.training_rms,
                   training_band=args.training_band, **_fb_options(args), poly_tau=args.poly_tau,
                   poly_spacing=args.poly_spacing, fastpath=args.fastpath)
    J = s["J"]
    if J:
        print(format_J(J))
    else:
        print(f"unstable: {s.get('message', '')}")
    if args.trials:
        print(f"stable fraction: {s['stable_fraction']:.3f} over {args.trials} trials")
    print(f"summary: {args.out}/summary.json  report: {args.out}/report.md")
    return 0 if s["stable"] else 1
