"""Generic FMU exporter for any model described with CasADi (the plant, native controllers, the structure).

One C wrapper (``fmu/fmu_core.c`` + ``fmu/fmi2_wrapper.c`` / ``fmu/fmi3_wrapper.c``) serves every model; the
model-specific part is CasADi-generated C plus a generated ``model_config.h``. Pieces:

* `spec.Var`, `spec.ModelSpec`: variables (name, start, unit, description, bounds; parameters may be Boolean)
  and the CasADi functions. Continuous models give ``ode(x, u, p) -> xdot`` (FMI 2 ME + CS; CS integrates with
  RK4 in ceil(h / cs_step_max) substeps, ``cs_step_max`` being a tunable parameter); discrete models give
  ``update(x, u, p, h) -> x_next`` (CS only, one update per doStep). Both give ``output(x, u, p) -> y``.
  Linear continuous models may set ``exact_zoh=True`` (optionally with ``zoh_guard(x, u, p) >= 0`` marking where
  they are linear): doStep then applies the exact zero-order-hold map expm([[A, B], [0, 0]] h), computed in C
  and refreshed when a parameter or h changes, falling back to RK4 where the guard fails; the Boolean parameter
  ``cs_exact_zoh`` switches it off at run time.
* `export.export_fmu(spec, fmi=2|3, out=None) -> Path`: generate, compile (gcc), zip with sources, cache by
  content under ``cache_dir()/fmu``. Parameter bounds are enforced at set time (fmi2Error and a log message
  naming the variable); NaN/Inf inputs and unknown value references give fmi2Error; FMU state get/set/serialize,
  reset, units, DefaultExperiment and output dependencies (from the CasADi sparsity) come for free.
  ``ModelSpec.warnings = [(output, message)]``: at each doStep the FMU logs ``message`` once with Warning status
  (category ``logStatusWarning``, also with debug logging off) when that output turns non-zero, naming the time
  and the inputs it depends on; doStep still returns OK (used for "input outside the training range").
* `chost.run_fmu(fmu, inputs, outputs, h, parameters=None, repeat=1, cpu=None) -> HostResult`: run an FMI 2 CS
  FMU in a plain C host (built at run time); ``HostResult.y``, ``.y0``, ``[name]``, ``.us_per_step``.

Example: a discrete PI controller ``u_k = kp e_k + ki s_k``, ``s_{k+1} = s_k + h e_k``::

    import casadi as ca
    from lsffc_cosim.fmi.spec import ModelSpec, Var
    from lsffc_cosim.fmi.export import export_fmu
    from lsffc_cosim.fmi.chost import run_fmu

    x, e, p, h = ca.SX.sym("s"), ca.SX.sym("e"), ca.SX.sym("p", 2), ca.SX.sym("h")
    spec = ModelSpec(
        name="pi_controller",
        states=[Var("s", 0.0, "m.s", "integral of the error")],
        inputs=[Var("e", 0.0, "m", "control error")],
        outputs=[Var("u", 0.0, "V", "valve command")],
        parameters=[Var("kp", 2.0, "V/m", min=0.0), Var("ki", 95.0, "V/(m.s)", min=0.0)],
        output=ca.Function("g", [x, e, p], [p[0] * e + p[1] * x]),
        update=ca.Function("f", [x, e, p, h], [x + h * e]),
        model_exchange=False, default_experiment=(0.0, 1.0, 1 / 4096))
    fmu = export_fmu(spec, fmi=2)                      # -> cached .fmu path (FMI 2.0 CS)
    res = run_fmu(fmu, {"e": [1.0] * 10}, ["u"], h=1e-3)
    res["u"], res.us_per_step                          # outputs after each doStep, C cost per step

Variable names must be unique across states, inputs, outputs and parameters (prefix states, e.g. ``state_x``);
``cs_step_max`` and ``der(<state>)`` are added by the exporter for continuous models.
"""
