"""Reports of the experimental study (paper §4.3): ``table7.csv``, ``table7.md`` and Figs. 15-25 as PNG.

Everything here reads the summary dict `lsffc_cosim.paper.experimental.run_experimental_study` builds (and, for
the figures, its filtered records and predictions); nothing is computed that the summary does not hold.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..atomic import write_text
from . import filtering
from .experimental_protocols import (FF_RUNS, FF_SKIP, MODELS, NOMINAL_MAX_SPEED, PAPER_VARIANT, STEADY_SKIP_CYCLES,
                                     VARIANTS)

if TYPE_CHECKING:
    from .experimental import Record


def _fmt(v, nd=2):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


CSV_COLUMNS = ["model", "test", "in_table7", "amplitude_mm", "frequency_hz", "trained_on", "paper_max_steady_ne_pct",
               "lssvm_max_steady_ne_pct", "lssvm_max_steady_ne_raw_pct",
               *[f"lssvm_{v}_max_steady_ne_pct" for v in VARIANTS if v != PAPER_VARIANT],
               "best_variant", "lssvm_best_max_steady_ne_pct", "p_loop_max_steady_ne_pct", "pidf_max_steady_ne_pct",
               *[k + s for k, _, _ in FF_RUNS for s in ("_max_steady_ne_pct", "_true_max_steady_ne_pct")],
               "ff_mean_offset_mm", "ff_max_steady_ne_offset_removed_pct", "peak_speed_m_s", "beyond_nominal_speed",
               "extrapolated"]
#: rig tracking columns of table7.md: (row key, header)
FF_TABLE = (("p_loop_max_steady_ne_pct", "P loop alone (%)"), ("pidf_max_steady_ne_pct", "PIDF (%)"),
            ("ff_max_steady_ne_pct", "FF Table 6 (%)"), ("ff_p_max_steady_ne_pct", "FF Table 6 + P (%)"),
            ("ff_linear_lags5_max_steady_ne_pct", "FF linear-lags5 (%)"),
            ("ff_linear_lags5_p_max_steady_ne_pct", "FF linear-lags5 + P (%)"),
            ("ff_best_max_steady_ne_pct", "FF best (%)"), ("ff_best_p_max_steady_ne_pct", "FF best + P (%)"))


# ---------------------------------------------------------------------------------------------------- tables
def write_table7(out: Path, summary: dict) -> None:
    """``table7.csv`` (one row per model and test, `CSV_COLUMNS`) and ``table7.md`` (Table 7, the feed-forward
    runs on the rig, the sensitivity studies, the reference-voltage check and the fitted models)."""
    write_text(out / "table7.csv", _table7_csv(summary["rows"]))
    rig = summary["config"].get("rig")
    vmax = rig["max_speed_m_s"] if rig else NOMINAL_MAX_SPEED
    md = _md_table7(summary, rig, vmax)
    if any("ff_max_steady_ne_pct" in r for r in summary["rows"]):
        md += _md_feedforward(summary["rows"], vmax)
    md += _md_sensitivity(summary["sensitivity"])
    md += _md_reference_voltage(summary.get("reference_voltage_input_check"), summary["rows"])
    md += _md_models(summary)
    write_text(out / "table7.md", "\n".join(md))


def _table7_csv(rows: list[dict]) -> str:
    buf = [",".join(CSV_COLUMNS)]
    for r in rows:
        buf.append(",".join("" if r.get(c) is None else str(r.get(c)) for c in CSV_COLUMNS))
    return "\n".join(buf) + "\n"


def _md_table7(summary: dict, rig: dict | None, vmax: float) -> list[str]:
    """Title, source, Table 7 (paper vs ours, per variant) and the target."""
    rows = summary["rows"]
    others = [v for v in VARIANTS if v != PAPER_VARIANT]
    md = ["# Table 7 (paper section 4.3): normalized errors of the trained models", "",
          f"Source: {summary['source']}{' (quick configuration)' if summary['quick'] else ''}. "
          "LS-SVM columns: max |NE| (Eq. 7) of the predicted command (input) voltage against the filtered logged "
          "command (and against the raw logged command), over the steady state (from the third cycle of the record "
          "on). `Ours` is the model of Table 6 (the paper's configuration); the variant columns fit the same "
          "training records with other input layers (" + ", ".join(f"`{v}`" for v in others) + "; `fig4` is the "
          "paper's Fig. 4 layout with stop operators of the voltage and of its rate); `best` is chosen by "
          f"`{summary.get('selection', 'blocked-cv')}`, {summary.get('variant_selection', '')}.", ""]
    if rig:
        md += [f"Rig actuator: `{rig['plant']}` ({rig['variant']} variant), +-{1e3 * rig['stroke_m']:g} mm <-> "
               f"+-10 V, Table 5 amplitudes x {rig['amplitude_scale']:g}, no-load speed at full spool "
               f"{vmax:.3g} m/s.", ""]
    head = ("| Model | Test data | Amp (mm) | Freq (Hz) | Paper (%) | Ours LS-SVM (%) | Ours vs raw (%) | "
            + " | ".join(f"{v} (%)" for v in others) + " | best | best (%) |")
    sep = "|---|---|---|---|---|---|---|" + "---|" * len(others) + "---|---|"
    md += [head, sep]
    for m in (1, 2, 3, 4):
        mr = [r for r in rows if r["model"] == m]
        if not mr:
            continue
        for r in mr:
            md.append(f"| Model {m} | Data #{r['test']}{' (trained)' if r['trained_on'] else ''} | "
                      f"{_fmt(r['amplitude_mm'], 0)} | {_fmt(r['frequency_hz'], 1)} | "
                      f"{_fmt(r['paper_max_steady_ne_pct'])} | "
                      f"{_fmt(r['lssvm_max_steady_ne_pct'])} | {_fmt(r['lssvm_max_steady_ne_raw_pct'])} | "
                      + " | ".join(_fmt(r.get(f"lssvm_{v}_max_steady_ne_pct")) for v in others)
                      + f" | {r.get('best_variant', '-')} | {_fmt(r.get('lssvm_best_max_steady_ne_pct'))} |")
        info = next(i for i in summary["models"] if i["model"] == m)
        md.append(f"| **Model {m} mean** | | | | {_fmt(info['paper_mean_ne_pct'])} | "
                  f"**{_fmt(info['mean_ne_pct'])}** | |" + " |" * len(others) + " | |")
    tg = summary["targets"]
    md += ["", f"Target: max steady NE <= {tg['target_pct']:g} % on every test set of Models 1-4 "
               f"(paper: up to 12.85 %, means 3.4-5.65 %). Table 6 configuration: max "
               f"{_fmt(tg['models_1_4_max_steady_ne_pct'])} % -> {'met' if tg['met'] else 'NOT met'}; best variant: "
               f"max {_fmt(tg.get('best_models_1_4_max_steady_ne_pct'))} % -> "
               f"{'met' if tg.get('best_met') else 'NOT met'}.", ""]
    return md + _md_selection(summary, others)


def _md_selection(summary: dict, others: list[str]) -> list[str]:
    """Per model: each variant's record-cv criterion (when that rule ran), the pick, and blocked-cv's pick."""
    models = [i for i in summary["models"] if i.get("variants")]
    if not models:
        return []
    names = [PAPER_VARIANT, *others]
    has_rcv = any("record_cv_gm_pct" in v for i in models for v in i["variants"].values())
    md = ["### Variant selection (training records only)", ""]
    if has_rcv:
        md += ["record-cv: geometric mean of the two held-out max steady NE (%), each variant fitted on one training "
               "record and predicting the other's command.", "",
               "| Model | " + " | ".join(f"{v} (%)" for v in names) + " | pick | blocked-cv pick |",
               "|---|" + "---|" * len(names) + "---|---|"]
        for i in models:
            md.append(f"| Model {i['model']} | " + " | ".join(
                _fmt(i["variants"].get(v, {}).get("record_cv_gm_pct")) for v in names)
                + f" | {i['best_variant']} | {i.get('blocked_cv_pick', '-')} |")
    else:
        md.append("Picks: " + ", ".join(f"Model {i['model']} `{i['best_variant']}`" for i in models) + ".")
    return md + [""]


def _md_feedforward(rows: list[dict], vmax: float) -> list[str]:
    """The feed-forward runs on the rig: NE per model and test, offsets, speeds, and the runs that drift."""
    md = ["## Feed-forward on the rig", "",
           "Each model turns the desired trajectory into a valve command: `FF` sends it straight to the valve "
           "(P loop bypassed), `+ P` keeps the rig's P loop on and adds its correction (the 2-DOF structure); "
           "`P loop alone` is the rig's own controller on the same protocol, `PIDF` a PIDF in place of its P gain, "
           "tuned for this actuator by ITAE on its linear model over the training protocols of Models 1-4. "
           "Max |NE| of the LVDT displacement "
           "against the reference over the steady state. Open loop the actuator without specimen integrates, so "
           "a start-up or bias error of the command stays as an offset and grows into drift (the offset column); "
           f"protocols faster than the actuator's {vmax:.3g} m/s cannot be tracked at all.", "",
           "| Model | Test data | " + " | ".join(h for _, h in FF_TABLE) +
           " | FF offset (mm) | FF, offset removed (%) | Peak speed (m/s) |",
           "|---|---|" + "---|" * len(FF_TABLE) + "---|---|---|"]
    for r in rows:
        if "ff_max_steady_ne_pct" not in r:
            continue
        speed = _fmt(r.get("peak_speed_m_s"))
        if r.get("beyond_nominal_speed"):
            speed += f" (> {vmax:.3g})"
        md.append(f"| Model {r['model']} | Data #{r['test']} | " + " | ".join(_fmt(r.get(k)) for k, _ in FF_TABLE)
                  + f" | {_fmt(r.get('ff_mean_offset_mm'))} | {_fmt(r.get('ff_max_steady_ne_offset_removed_pct'))}"
                  f" | {speed} |")
    drifting = [r for r in rows if r.get("ff_max_steady_ne_pct") is not None and r.get("ff_p_max_steady_ne_pct")
                is not None and r["ff_max_steady_ne_pct"] > 2 * r["ff_max_steady_ne_offset_removed_pct"]]
    if drifting:
        md += ["", "Drift: open loop the Table 6 model's error is mostly offset (more than half of the max NE goes "
                   "away with the mean offset) on " + ", ".join(f"Model {r['model']} Data #{r['test']}"
                                                                for r in drifting) +
               ": the actuator integrates a small bias of the predicted command. With the P loop on, the same "
               "model reaches " + ", ".join(f"{_fmt(r['ff_p_max_steady_ne_pct'])} %" for r in drifting) + "."]
    md.append("")
    return md


def _md_sensitivity(sens: dict) -> list[str]:
    """Kernel (Fig. 20) and neuron (Fig. 21) sensitivity, with the paper's findings beside ours."""
    md: list[str] = []
    if sens["kernel"]:
        md += _md_section(
            "## Kernel sensitivity (Model 2 linear vs Model 8 RBF, Fig. 20)",
            ["Model", "Kernel", "NE Data #9 (trained) (%)", "NE Data #14 (trained) (%)", "NE Data #10 (%)",
             "Mean NE Data #9-14 (%)", "Fit (s)", "Step (us)"],
            [[k["model"], k["kernel"], _fmt(k["ne_trained_pct"][0]), _fmt(k["ne_trained_pct"][1]),
              _fmt(k["ne_data10_pct"]), _fmt(k["mean_ne_pct"]), _fmt(k["fit_s"]), _fmt(k["step_us"], 1)]
             for k in sens["kernel"]],
            "Paper: the RBF model fits its training data more closely but predicts other excitations worse. "
            "Ours: " + "; ".join(f for f in sens["findings"] if f.startswith("kernel")) + ".")
    if sens["neurons"]:
        md += _md_section(
            "## Neuron sensitivity (Models 5, 6, 2, 7: 10, 50, 100, 150 stop operators, Fig. 21)",
            ["Model", "Neurons", "NE Data #9 (%)", "NE Data #14 (%)", "Mean NE Data #9-14 (%)", "Fit (s)",
             "Predict (us/sample)", "Step (us)"],
            [[k["model"], k["n_neurons"], _fmt(k["ne_data9_pct"]), _fmt(k["ne_data14_pct"]), _fmt(k["mean_ne_pct"]),
              _fmt(k["fit_s"]), _fmt(k["predict_us_per_sample"], 3), _fmt(k["step_us"], 1)]
             for k in sens["neurons"]],
            "Paper: 10 neurons overshoot, 50 and 100 agree with the reference, more neurons add high-frequency "
            "error and cost; 100 chosen. Ours: " + "; ".join(f for f in sens["findings"] if f.startswith("neurons"))
            + ". Fit time includes the CSA + Nelder-Mead tuning; step = one streaming prediction (Python).")
    return md


def _md_section(title: str, header: list[str], rows: list[list], note: str) -> list[str]:
    """A Markdown section: title, a table (``header``, ``rows`` of cells) and a closing paragraph."""
    return [title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(str(c) for c in r) + " |" for r in rows), "", note, ""]


def _md_reference_voltage(leak: dict | None, rows: list[dict]) -> list[str]:
    """Model 2 with the reference voltage as an input, against ours without it (why it is not an input)."""
    if not leak:
        return []
    ours = {str(r["test"]): r["lssvm_max_steady_ne_pct"] for r in rows if r["model"] == 2}
    vals = ", ".join(f"#{d}: {v:.2f} ({_fmt(ours.get(d))})" for d, v in leak["max_steady_ne_pct"].items())
    return ["## Input layer: the reference voltage as an input", "",
           "The paper's input layer lists the input voltage. In a P-loop log the input (command) voltage is the "
           "target, and the reference voltage fixes it by Eq. 8 wherever the command is not saturated. Model 2 "
           "with the filtered reference voltage as an extra input: max steady NE (%) per test, ours without it "
           f"in brackets: {vals}. Whatever its accuracy, such a model needs the reference voltage of a running "
           "P loop, which is what feed-forward replaces; our models use the feedback voltage, its derivative "
           "and the stop operators only.", ""]


def _md_models(summary: dict) -> list[str]:
    """The fitted models (hyper-parameters, solver, training size, fit time), those skipped, and the runtime."""
    md = ["## Models", "",
           "| Model | Training data | Neurons | Kernel | gamma | sigma^2 | Solver | Training samples | Fit (s) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for i in summary["models"]:
        sigma2 = "-" if i["sigma2"] is None else f"{i['sigma2']:.4g}"
        train = ", ".join(f"#{d}" for d in i["training_data"])
        md.append(f"| {i['model']} | {train} | {i['n_neurons']} | {i['kernel']} | {i['gamma']:.4g} | {sigma2} | "
                  f"{i['solver']} | {i['n_training_samples']} | {_fmt(i['fit_s'])} |")
    if summary["skipped_models"]:
        md += ["", f"Not trained (training logs missing): Models {', '.join(map(str, summary['skipped_models']))}."]
    md += ["", f"Runtime: {summary['elapsed_s']:.1f} s before the figures (total in summary.json).", ""]
    return md


# ---------------------------------------------------------------------------------------------------- figures
class _Figures:
    """Saves each finished figure into the output folder (Agg canvas, `lsffc_cosim.figures`) and keeps its name."""

    def __init__(self, out: Path):
        self.out = out
        self.written: list[str] = []

    def save(self, fig, name: str) -> None:
        from ..figures import save_png

        fig.tight_layout()
        save_png(fig, self.out / name, dpi=110)
        self.written.append(name)


def write_figures(out: Path, summary: dict, records: dict[int, Record],
                  predictions: dict[tuple[int, int], np.ndarray]) -> list[str]:
    """Figs. 15-24 (Fig. 25 with the feed-forward runs of a rig study) as PNG in ``out``; the names written (a
    figure whose records are missing is left out)."""
    figs = _Figures(out)
    _fig15_input_vs_feedback(figs, records)
    _figs16_19_filtering(figs, records)
    _fig20_21_sensitivity(figs, records, predictions)
    _model_figure(figs, records, predictions, "fig22_model1.png", "Fig. 22: Model 1 (Data #4-8)", (1,))
    _model_figure(figs, records, predictions, "fig23_model2.png", "Fig. 23: Model 2 (Data #9-14)", (2,))
    _model_figure(figs, records, predictions, "fig24_models3_4.png",
                  "Fig. 24: Model 3 (Data #15-17) and Model 4 (Data #18-20)", (3, 4))
    _fig25_feedforward(figs, summary["rows"])
    return figs.written


def _steady_slice(r: Record, cycles: float = 3.0) -> slice:
    fs = r.log.sample_rate_hz
    a = int(round(STEADY_SKIP_CYCLES * fs / r.frequency_hz))
    return slice(a, min(r.t.size, a + int(round(cycles * fs / r.frequency_hz))))


def _fig15_input_vs_feedback(figs: _Figures, records: dict[int, Record]) -> None:
    """Fig. 15: input (command) and feedback voltage, 20 mm at 1 Hz (Data #10)."""
    from ..figures import subplots

    if 10 not in records:
        return
    r = records[10]
    lg = r.log
    k = lg.time <= 3.0 / r.frequency_hz
    fig, ax = subplots(figsize=(8, 3.5))
    ax.plot(lg.time[k], lg.v_cmd[k], label="input (command) voltage")
    ax.plot(lg.time[k], lg.v_fdbk[k], label="feedback voltage")
    ax.set(xlabel="time (s)", ylabel="V", title="Fig. 15: input vs feedback voltage, Data #10 (20 mm, 1 Hz)")
    ax.legend()
    figs.save(fig, "fig15_input_vs_feedback.png")


def _figs16_19_filtering(figs: _Figures, records: dict[int, Record]) -> None:
    """Figs. 16-19: original vs filtered signals and derivatives, 20 mm at 2 Hz (Data #16)."""
    from ..figures import subplots

    if 16 not in records:
        return
    r = records[16]
    dt = r.log.dt
    k = slice(0, min(r.t.size, int(round(3 / r.frequency_hz / dt))))
    for num, name, raw, filt, what in (
            (16, "fig16_input_filtered.png", r.v_cmd_raw, r.v_cmd, "input voltage"),
            (17, "fig17_input_derivative.png", r.v_cmd_raw, r.v_cmd, "derivative of the input voltage"),
            (18, "fig18_feedback_filtered.png", r.v_fdbk_raw, r.v_fdbk, "feedback voltage"),
            (19, "fig19_feedback_derivative.png", r.v_fdbk_raw, r.v_fdbk, "derivative of the feedback voltage")):
        if "derivative" in what:
            raw = filtering.derivative(raw, dt)
            filt = filtering.derivative(filt, dt)
        fig, ax = subplots(figsize=(8, 3.5))
        ax.plot(r.t[k], raw[k], lw=0.6, label="original")
        ax.plot(r.t[k], filt[k], lw=1.4, label="filtered (0.1-10 Hz, zero phase)")
        ax.set(xlabel="time (s)", ylabel="V/s" if "derivative" in what else "V",
               title=f"Fig. {num}: {what}, Data #16 (20 mm, 2 Hz)")
        ax.legend()
        figs.save(fig, name)


def _compare(axes, records: dict[int, Record], predictions, models, d: int, title: str) -> None:
    """One column of Figs. 20/21: the models' predictions of Data #d over three steady cycles, and their NE."""
    ax, ax_ne = axes
    if d not in records:
        ax.set_visible(False)
        ax_ne.set_visible(False)
        return
    r = records[d]
    k = _steady_slice(r)
    peak = np.max(np.abs(r.v_cmd))
    ax.plot(r.t[k], r.v_cmd[k], "k", lw=2.0, label="reference (filtered log)")
    for m in models:
        if (m, d) in predictions:
            v = predictions[(m, d)]
            spec = MODELS[m]
            label = f"Model {m} ({spec.kernel}, {spec.n_neurons})"
            ax.plot(r.t[k], v[k], lw=1.0, label=label)
            ax_ne.plot(r.t[k], 100 * (r.v_cmd[k] - v[k]) / peak, lw=0.9, label=label)
    ax.set(ylabel="input voltage (V)", title=title)
    ax.legend(fontsize=7)
    ax_ne.set(xlabel="time (s)", ylabel="normalized error (%)")


def _fig20_21_sensitivity(figs: _Figures, records: dict[int, Record], predictions) -> None:
    """Fig. 20 (kernel: Models 2 and 8) and Fig. 21 (neurons: Models 5, 6, 2, 7)."""
    from ..figures import subplots

    if any((m, d) in predictions for m in (2, 8) for d in (9, 10)):
        fig, axes = subplots(2, 2, figsize=(11, 6), sharex="col")
        _compare(axes[:, 0], records, predictions, (2, 8), 9, "Fig. 20a: Model 2 (linear) vs 8 (RBF), trained Data #9")
        _compare(axes[:, 1], records, predictions, (2, 8), 10, "Fig. 20b: tested with Data #10")
        figs.save(fig, "fig20_kernel.png")
    if any((m, d) in predictions for m in (5, 6, 2, 7) for d in (9, 14)):
        fig, axes = subplots(2, 2, figsize=(11, 6), sharex="col")
        _compare(axes[:, 0], records, predictions, (5, 6, 2, 7), 9, "Fig. 21a: 10/50/100/150 neurons, Data #9")
        _compare(axes[:, 1], records, predictions, (5, 6, 2, 7), 14, "Fig. 21b: Data #14")
        figs.save(fig, "fig21_neurons.png")


def _model_figure(figs: _Figures, records: dict[int, Record], predictions, name: str, title: str, models) -> None:
    """Figs. 22-24: every test of the models, prediction against the filtered command and its NE."""
    from ..figures import subplots

    cols = [(m, d) for m in models for d in MODELS[m].tests if (m, d) in predictions]
    if not cols:
        return
    fig, axes = subplots(2, len(cols), figsize=(2.8 * len(cols) + 1, 5.2), squeeze=False)
    for j, (m, d) in enumerate(cols):
        r = records[d]
        k = _steady_slice(r)
        v = predictions[(m, d)]
        axes[0, j].plot(r.t[k], r.v_cmd[k], "k", lw=1.6, label="reference")
        axes[0, j].plot(r.t[k], v[k], "r", lw=0.9, label="LS-SVM")
        axes[0, j].set_title(f"Model {m}, Data #{d}", fontsize=9)
        ne = 100 * (r.v_cmd - v) / np.max(np.abs(r.v_cmd))
        t_ss = r.t[0] + STEADY_SKIP_CYCLES / r.frequency_hz
        axes[1, j].plot(r.t[1:], ne[1:], lw=0.7)
        lim = 1.5 * max(np.max(np.abs(ne[r.t >= t_ss])), 0.5)
        axes[1, j].set_ylim(-lim, lim)  # the first samples (derivative start-up) go off the scale
        axes[1, j].axvline(t_ss, color="0.6", ls="--", lw=0.8)
        axes[1, j].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("input voltage (V)")
    axes[1, 0].set_ylabel("normalized error (%)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    figs.save(fig, name)


def _fig25_feedforward(figs: _Figures, rows: list[dict]) -> None:
    """Fig. 25 (ours): the first test of each model under feed-forward on the rig, and every run's NE."""
    from ..figures import subplots

    ffrows = [r for r in rows if "_ff" in r]
    if not ffrows:
        return
    firsts = [next(r for r in ffrows if r["model"] == m) for m in (1, 2, 3, 4)
              if any(r["model"] == m for r in ffrows)]
    fig, axes = subplots(1, len(firsts) + 1, figsize=(3.2 * (len(firsts) + 1) + 1, 3.8), squeeze=False)
    for j, row in enumerate(firsts):
        t, x_ref, x_meas, _ = row["_ff"]
        f = row["frequency_hz"]
        k = (t >= FF_SKIP / f) & (t < (FF_SKIP + 3) / f)
        axes[0, j].plot(t[k], x_ref[k], "k", lw=1.6, label="reference")
        axes[0, j].plot(t[k], x_meas[k], "r", lw=0.9, label="LVDT, feed-forward")
        axes[0, j].set(title=f"Model {row['model']}, Data #{row['test']}", xlabel="time (s)", ylabel="mm")
        axes[0, j].legend(fontsize=7)
    ax = axes[0, -1]
    labels = [f"{r['model']}/#{r['test']}" for r in ffrows]
    ax.bar(range(len(ffrows)), [r["ff_max_steady_ne_pct"] for r in ffrows],
           color=["tab:red" if r["beyond_nominal_speed"] else "tab:blue" for r in ffrows])
    ax.set_xticks(range(len(ffrows)), labels, rotation=90, fontsize=7)
    ax.set(ylabel="max steady NE (%)", title="feed-forward NE (red: > 0.5 m/s)")
    fig.suptitle("Feed-forward on the virtual rig (P loop bypassed)")
    figs.save(fig, "fig25_feedforward.png")
