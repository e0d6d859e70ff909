"""Writers for the numerical study's report: Table 3 (Markdown + CSV), Figures 8-10-like PNGs, summary.json.

Every file is written to a temporary name in the output folder and renamed, so a reader never sees half a file.
The numbers come in as a summary dict (schema in `lsffc_cosim.paper.numerical`); nothing here computes results.
"""
from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from ..atomic import write_bytes, write_json, write_text


def _fmt(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if v != 0 and abs(v) < 10.0 ** -digits:  # keep two significant digits of very small errors
        return f"{v:.2g}"
    return f"{v:.{digits}f}"


def table3_columns(variants: Iterable[str], ploop_variants: Iterable[str] = (),
                   closedloop_variants: Iterable[str] = (), ploop_only: bool = False) -> list[tuple[str, str]]:
    """(row key, header) pairs of Table 3, in order."""
    cols = [("model", "Model"), ("test", "Test data"), ("pid_max_steady_ne_pct", "PIDF (%)"),
            ("lssvm_max_steady_ne_pct", "LS-SVM best (%)")]
    for v in variants:
        cols.append((f"lssvm_{v}_max_steady_ne_pct", f"LS-SVM {v} (%)"))
    for v in ploop_variants:
        cols.append((f"lssvm_{v}_ploop_max_steady_ne_pct", f"LS-SVM {v} + P loop (%)"))
    if ploop_only:
        cols.append(("ploop_only_max_steady_ne_pct", "P loop alone (%)"))
    closedloop_variants = list(closedloop_variants)
    if closedloop_variants:
        cols.append(("lssvm_closedloop_max_steady_ne_pct", "LS-SVM best on the closed loop (%)"))
    for v in closedloop_variants:
        cols.append((f"lssvm_{v}_closedloop_max_steady_ne_pct", f"LS-SVM {v} on the closed loop (%)"))
    cols.append(("paper_lssvm_max_steady_ne_pct", "paper LS-SVM (%)"))
    return cols


def _selection_sentence(what: str, sel: Mapping, cv_key: str | None) -> str:
    """How a best variant was chosen: the displacement criterion (when used) and the search-cost criterion."""
    parts = []
    disp = _plant_table(sel)
    if disp:
        parts.append(f"{what}, chosen by the {disp['rule']}: "
                     + ", ".join(f"`{k}` {_fmt(v)} %" for k, v in disp["criterion_pct"].items()))
    if cv_key and sel.get(cv_key):
        rule = sel.get("voltage_cv_rule") or sel.get("rule", "")
        head = (f"the search-cost rule ({rule}) would pick `{sel.get('voltage_cv_pick')}`" if disp
                else f"{what}, chosen by the {rule}")
        parts.append(head + ": " + ", ".join(f"`{k}` {v:.3g}" for k, v in sel[cv_key].items()))
    return "; ".join(parts) + "."


def _plant_table(sel: Mapping):
    """The table of the plant-run selection rule that was used ("displacement-cv" or "tail-holdout"), or None."""
    return sel.get("displacement_cv") or sel.get("tail_holdout")


CONFIGURATION_LABELS = {"open_loop": "open loop", "ploop": "+ P loop", "closed_loop": "on the closed loop"}


def _same_configuration_lines(same: Mapping) -> list[str]:
    """The training-data pick and the best stop-operator variant against linear-lags5 in the same configuration."""
    if not same:
        return []
    lines = ["Against `linear-lags5` in the same configuration, on its worst test set (ratio = linear-lags5 / the "
             "other on that test set; the issue's target is >= 3). The best stop-operator variant is chosen here on "
             "the test sets, in hindsight: an upper bound of what a training-data rule can get from the stop "
             "operators, not a result.", "",
             "| configuration | linear-lags5 worst (%) | on test | pick (training data) | pick there (%) | pick max "
             "(%) | ratio | best stop-operator variant (hindsight) | there (%) | ratio |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for conf, e in same.items():
        wt = e.get("linear_lags5_worst_test") or {}
        lines.append(f"| {CONFIGURATION_LABELS.get(conf, conf)} | {_fmt(e.get('linear_lags5_worst_pct'))} | "
                     f"model {wt.get('model')} Data #{wt.get('test')} | {e.get('pick', '-')} | "
                     f"{_fmt(e.get('pick_on_that_test_pct'))} | {_fmt(e.get('pick_max_pct'))} | "
                     f"{_fmt(e.get('pick_improvement_over_linear_lags5'), 2)} | "
                     f"{e.get('best_stop_operator_by_test_sets', '-')} | "
                     f"{_fmt(e.get('best_stop_operator_on_that_test_pct'))} | "
                     f"{_fmt(e.get('best_stop_operator_improvement_over_linear_lags5'), 2)} |")
    return lines + [""]


def write_table3(out_dir: Path, summary: Mapping) -> tuple[Path, Path]:
    """``table3.md`` and ``table3.csv``: one row per (model, test data set), then the mean of each model."""
    out_dir = Path(out_dir)
    variants = list(summary.get("variants", {}))
    closedloop = summary.get("closedloop") or {}
    cols = table3_columns(variants, summary.get("ploop", {}).get("variants", ()), closedloop.get("variants", ()),
                          ploop_only=bool(rows_have(summary, "ploop_only_max_steady_ne_pct")))
    rows = list(summary["rows"])
    means = summary.get("means", {})

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([k for k, _ in cols])
    for r in rows:
        w.writerow([r.get(k, "") if k in ("model", "test") else _csv_num(r.get(k)) for k, _ in cols])
    for m, mv in means.items():
        w.writerow([m, "mean"] + [_csv_num(mv.get(k)) for k, _ in cols[2:]])
    csv_path = write_text(out_dir / "table3.csv", buf.getvalue())

    lines = ["# Table 3 (reproduction): maximum steady-state normalized error (%)", ""]
    cfg = summary.get("config", {})
    best = summary.get("best_variant", "")
    lines.append(f"Plant: `{cfg.get('plant', '?')}`, {cfg.get('sample_rate_hz', '?')} Hz, steady state = after "
                 f"{cfg.get('skip_cycles', '?')} periods of the protocol. LS-SVM best = `{best}`. "
                 "Paper column: Sharghi et al. 2020, Table 3 (LS-SVM).")
    protos = cfg.get("protocols", {})
    if protos:
        by_dur: dict = {}
        for n, pr in protos.items():
            by_dur.setdefault((pr["duration_s"], pr["steady_start_s"]), []).append(f"#{n}")
        lines.append("")
        lines.append("Records (open-loop protocol -> actuator FMU, every run through the co-simulation master): " +
                     "; ".join(f"Data {', '.join(ns)}: {d:g} s, steady from {ss:.2f} s"
                               for (d, ss), ns in by_dur.items())
                     + (f"; {cfg['untrained']['excitation']}: {cfg['untrained']['duration_s']:g} s, steady from "
                        f"{cfg['untrained']['steady_start_s']:.2f} s" if cfg.get("untrained") else "") + ".")
    sel = summary.get("best_variant_selection", {})
    if sel.get("criterion_v2"):
        lines.append("")
        lines.append(_selection_sentence(f"Best variant = `{best}`", sel, "criterion_v2"))
    psel = (summary.get("ploop") or {}).get("best_variant_selection") or {}
    if _plant_table(psel):
        lines.append("")
        lines.append(_selection_sentence(f"Best + P loop = `{summary['ploop']['best_variant']}`", psel, None))
    lines.append("")
    lines.append("| " + " | ".join(h for _, h in cols) + " |")
    lines.append("|" + "---|" * len(cols))
    for r in rows:
        cells = [str(r["model"]), f"Data #{r['test']}"] + [_fmt(r.get(k)) for k, _ in cols[2:]]
        lines.append("| " + " | ".join(cells) + " |")
    for m, mv in means.items():
        cells = [f"**{m}**", "mean"] + [_fmt(mv.get(k)) for k, _ in cols[2:]]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    ploop = summary.get("ploop")
    if ploop:
        lines.append(f"+ P loop: the same fitted model with a proportional loop closed around it, u = u_ff + kp "
                     f"(x_ref - x), kp = {ploop['kp']:g} {ploop['unit']} ({ploop['source']}). P loop alone: "
                     "u = kp (x_ref - x), no feed-forward.")
        lines.append("")
    if closedloop.get("variants"):
        sel = closedloop.get("best_variant_selection", {})
        crit = sel.get("criterion_m2") or {}
        lines.append(f"On the closed loop (kp = {closedloop['kp']:g} {closedloop['unit']}): "
                     f"{closedloop.get('description', '')}. "
                     + (_selection_sentence(f"Best on the closed loop = `{closedloop.get('best_variant')}`", sel,
                                            "criterion_m2") if crit
                        else f"Best on the closed loop = `{closedloop.get('best_variant')}`."))
        lines.append("")
    lines += _same_configuration_lines(summary.get("same_configuration") or {})
    drift = summary.get("drift", [])
    if drift:
        lines.append("Drift: in these runs the error is mostly an offset that grows open loop (the one-period mean "
                     "of NE wanders by more than half the max NE): the plant integrates the feed-forward's small "
                     "voltage bias, so the open-loop figure measures the bias, not the tracking. " +
                     "; ".join(f"`{d['variant']}` model {d['model']} Data #{d['test']}: "
                               f"{_fmt(d['max_steady_ne_pct'])} %"
                               f" (drift {_fmt(d['drift_pct'])} %" +
                               (f", + P loop {_fmt(d['ploop_max_steady_ne_pct'])} %)" if 'ploop_max_steady_ne_pct' in d
                                else ")") for d in drift) + ".")
        lines.append("")
    if variants:
        lines.append("Variants:")
        lines.append("")
        for v, spec in summary["variants"].items():
            lines.append(f"- `{v}`: {spec.get('description', '')}")
        lines.append("")
    if variants and all(f"lssvm_{v}_voltage_rmse_v" in r for r in rows for v in variants):
        lines.append("RMS error of the predicted valve voltage against the protocol's voltage (V), the input side of "
                     "the same runs (the plant integrates below ~1 rad/s, so a small voltage bias becomes a large "
                     "displacement drift):")
        lines.append("")
        lines.append("| Model | Test data | protocol voltage RMS (V) | "
                     + " | ".join(f"{v} error RMS (V)" for v in variants) + " |")
        lines.append("|---|---|---|" + "---|" * len(variants))
        for r in rows:
            lines.append(f"| {r['model']} | Data #{r['test']} | {_fmt(r.get('voltage_rms_v'), 3)} | " +
                         " | ".join(_fmt(r[f'lssvm_{v}_voltage_rmse_v'], 4) for v in variants) + " |")
        lines.append("")
    untrained = summary.get("untrained", [])
    if untrained:
        ucols = [("pid_max_steady_ne_pct", "PIDF (%)"), ("lssvm_max_steady_ne_pct", "LS-SVM best (%)")] + \
            [(f"lssvm_{v}_max_steady_ne_pct", f"LS-SVM {v} (%)") for v in variants] + \
            [c for c in cols if c[0].startswith("ploop_only") or "_closedloop_" in c[0]]
        lines.append(f"## Excitation none of the models was trained on: {untrained[0].get('excitation', '')}")
        lines.append("")
        lines.append("| Model | " + " | ".join(h for _, h in ucols) + " |")
        lines.append("|---|" + "---|" * len(ucols))
        for r in untrained:
            lines.append(f"| {r['model']} | " + " | ".join(_fmt(r.get(k)) for k, _ in ucols) + " |")
        lines.append("")
    oor = summary.get("out_of_training_range", [])
    if oor:
        lines.append("The desired displacement left the model's training range (the model extrapolates) in: " +
                     "; ".join(f"{o['variant']} model {o['model']} on "
                               f"{'Data #' + str(o['test']) if isinstance(o['test'], int) else o['test']}"
                               for o in oor) + ".")
        lines.append("")
    if "pidf" in summary:
        p = summary["pidf"]["parameters"]
        lines.append("PIDF gains (" + summary["pidf"].get("method", "") + "): " +
                     ", ".join(f"{k} = {v:.4g}" for k, v in p.items()))
        lines.append("")
    if "elapsed_s" in summary:
        lines.append(f"Run time: {summary['elapsed_s']:.1f} s.")
    md_path = write_text(out_dir / "table3.md", "\n".join(lines) + "\n")
    return md_path, csv_path


def rows_have(summary: Mapping, key: str) -> bool:
    rows = summary.get("rows") or []
    return bool(rows) and all(key in r for r in rows)


def _csv_num(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return repr(float(v))


def write_arrays(path: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """Plain-array NPZ (readable with ``allow_pickle=False``), written atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v, dtype=float) for k, v in arrays.items()})
    return write_bytes(path, buf.getvalue())


def write_summary(out_dir: Path, summary: Mapping) -> Path:
    return write_json(Path(out_dir) / "summary.json", summary)


def plot_ne_figure(path: Path, title: str, panels: list[dict]) -> Path:
    """One figure in the style of the paper's Figs. 8-10: normalized error (%) against time, PID vs LS-SVM.

    ``panels``: ``{"label", "t", "ne_pid", "ne_lssvm", "steady_start"}`` (NE as fractions), optionally
    ``"lssvm_label"`` and ``"extra": [(label, ne), ...]``: further LS-SVM variants, drawn in a second column
    beside the PID on their own scale (so a large error does not flatten the first column).
    """
    from ..figures import save_png, subplots

    n = max(len(panels), 1)
    ncol = 2 if any(p.get("extra") for p in panels) else 1
    fig, axes = subplots(n, ncol, figsize=(8 * ncol if ncol == 1 else 13, 2.6 * n), squeeze=False)
    for row, p in zip(axes, panels):
        traces = [[(p.get("lssvm_label", "LS-SVM feed-forward"), p["ne_lssvm"])]]
        if ncol == 2:
            traces.append(list(p.get("extra", [])))
        for ax, tr in zip(row, traces):
            ax.plot(p["t"], 100 * np.asarray(p["ne_pid"]), lw=0.9, label="PID-controlled")
            for label, ne in tr:
                ax.plot(p["t"], 100 * np.asarray(ne), lw=0.9, label=label)
            if p.get("steady_start") is not None:
                ax.axvline(p["steady_start"], color="0.5", ls=":", lw=0.8, label="steady state from")
            ax.set_title(p["label"], fontsize=9)
            ax.set_ylabel("NE (%)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return save_png(fig, path, dpi=100)
