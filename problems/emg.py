"""Optimal stimulation timing vs EMG timing (Martin & Nichols 2018, Fig. 8 style).

EMG CSV columns: muscle, onset_deg, offset_deg, and optionally source, cadence.  Muscle names
are matched to Table 1 labels through problems/data/muscle_aliases.csv (and the Table 1 labels
and gait2392 names themselves); names that match nothing are reported, never dropped silently.
Differences are optimal minus EMG in crank degrees, wrapped to [-180, 180).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from .martin_nichols import table1

ALIAS_FILE = Path(__file__).parent / "data" / "muscle_aliases.csv"


def _key(name):
    return "".join(ch for ch in str(name).lower() if ch.isalnum())


def alias_table() -> dict:
    t = table1()
    out = {_key(r.muscle): r.muscle for r in t.itertuples()}
    out.update({_key(r.opensim_name): r.muscle for r in t.itertuples()})
    out.update({_key(r.opensim_name[:-2]): r.muscle for r in t.itertuples()})
    a = pd.read_csv(ALIAS_FILE, comment="#")
    out.update({_key(r.alias): r.label for r in a.itertuples()})
    return out


def wrap(deg):
    return (np.asarray(deg, float) + 180.0) % 360.0 - 180.0


def circular_stats(diff_deg):
    """Circular mean [deg] and circular standard deviation [deg] of angle differences."""
    r = np.radians(np.asarray(diff_deg, float))
    C, S = np.mean(np.cos(r)), np.mean(np.sin(r))
    R = np.hypot(C, S)
    return float(np.degrees(np.arctan2(S, C))), float(np.degrees(np.sqrt(-2 * np.log(max(R, 1e-300)))))


def r_squared(model_deg, emg_deg):
    """r^2 of model vs EMG angles, EMG unwrapped to within 180 deg of the model."""
    model = np.asarray(model_deg, float)
    emg = model - wrap(model - np.asarray(emg_deg, float))
    if len(model) < 3 or np.std(model) == 0 or np.std(emg) == 0:
        return float("nan")
    return float(np.corrcoef(model, emg)[0, 1] ** 2)


def read_emg(path) -> pd.DataFrame:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"EMG file not found: {path}")
    df = pd.read_csv(path, comment="#")
    missing = [c for c in ("muscle", "onset_deg", "offset_deg") if c not in df.columns]
    if missing:
        raise ValueError(f"{path.name}: missing column(s) {missing}; expected muscle, onset_deg, offset_deg "
                         f"[, source, cadence].")
    for c in ("onset_deg", "offset_deg"):
        if df[c].isna().any():
            raise ValueError(f"{path.name}: column '{c}' has empty values (rows "
                             f"{list(np.nonzero(df[c].isna().to_numpy())[0][:5] + 2)}).")
    return df


def match(emg: pd.DataFrame):
    aliases = alias_table()
    labels = [aliases.get(_key(n)) for n in emg.muscle]
    emg = emg.assign(label=labels)
    unknown = sorted(set(emg.muscle[emg.label.isna()]))
    return emg[emg.label.notna()].copy(), unknown


def compare(emg: pd.DataFrame, optimal: pd.DataFrame):
    """Per-muscle differences and summary statistics.  `optimal` has muscle (label), onset_deg, offset_deg."""
    matched, unknown = match(emg)
    opt = optimal.set_index("muscle")
    no_solution = sorted(set(matched.label) - set(opt.index))
    matched = matched[matched.label.isin(opt.index)]
    rows = []
    for r in matched.itertuples():
        o = opt.loc[r.label]
        rows.append({"muscle": r.label, "emg_name": r.muscle, "source": getattr(r, "source", ""),
                     "optimal_onset_deg": o.onset_deg, "emg_onset_deg": r.onset_deg,
                     "onset_difference_deg": float(wrap(o.onset_deg - r.onset_deg)),
                     "optimal_offset_deg": o.offset_deg, "emg_offset_deg": r.offset_deg,
                     "offset_difference_deg": float(wrap(o.offset_deg - r.offset_deg))})
    table = pd.DataFrame(rows)
    summary = {"matched": int(len(table)), "unknown_names": unknown, "without_solution": no_solution}
    if len(table):
        for what in ("onset", "offset"):
            mean, sd = circular_stats(table[f"{what}_difference_deg"])
            summary[what] = {"r2": r_squared(table[f"optimal_{what}_deg"], table[f"emg_{what}_deg"]),
                             "circular_mean_difference_deg": mean, "circular_sd_difference_deg": sd}
    return table, summary


def compare_emg(emg_csv, study_csv, out, log=print):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    study_csv = Path(study_csv)
    if not study_csv.exists():
        raise FileNotFoundError(f"{study_csv} not found: run `cyclingocp workloop` first or pass --study.")
    optimal = pd.read_csv(study_csv)
    optimal = optimal[optimal.success.astype(bool)]
    table, summary = compare(read_emg(emg_csv), optimal)
    table.to_csv(out / "emg_comparison.csv", index=False, float_format="%.4g")
    (out / "emg_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if summary["unknown_names"]:
        log(f"EMG names not matched (add them to {ALIAS_FILE.name}): {', '.join(summary['unknown_names'])}")
    if len(table):
        plot_timing(table, out / "emg_timing.png")
        for what in ("onset", "offset"):
            s = summary[what]
            log(f"{what}: r2 {s['r2']:.2f}, circular mean difference {s['circular_mean_difference_deg']:.1f} deg "
                f"(sd {s['circular_sd_difference_deg']:.1f})")
    log(f"wrote {out}/emg_comparison.csv ({summary['matched']} muscles)")
    return table, summary


def plot_timing(table, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 0.45 * len(table) + 1.5))

    def bar(y, on, off, **kw):
        on, off = on % 360, off % 360
        spans = [(on, off - on)] if off > on else [(on, 360 - on), (0, off)]
        ax.broken_barh(spans, (y, 0.35), **kw)

    for i, r in enumerate(table.itertuples()):
        bar(i + 0.05, r.optimal_onset_deg, r.optimal_offset_deg, color="C3", label="optimal stimulation" if i == 0 else None)
        bar(i - 0.4, r.emg_onset_deg, r.emg_offset_deg, color="0.5", label="EMG" if i == 0 else None)
    ax.set_yticks(range(len(table)))
    ax.set_yticklabels(table.muscle)
    ax.set_xlim(0, 360)
    ax.set_xticks(range(0, 361, 45))
    ax.set_xlabel("crank angle [deg] (0 = TDC)")
    ax.invert_yaxis()
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
