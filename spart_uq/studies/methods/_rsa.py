"""Regional sensitivity (Monte Carlo filtering) of a montecarlo study's events.

For each event of the file and each uncertain input, the two-sample
Kolmogorov-Smirnov distance between the input's values in the runs inside and
outside the event, with its p-value (rsa.csv), and a figure of the two CDFs.
An input whose distribution differs inside the event decides it; one whose
CDFs coincide does not, whatever its share of a variance.
"""
from __future__ import annotations

from . import Section


def rsa_table(study, folder, n_chunks):
    """rsa.csv of one variant: event, parameter, ks, p_value, n_in, n_out (None: no events)."""
    import numpy as np
    import pandas as pd

    from ...probability.reliability import regional_sensitivity
    from ...runner import read_chunks
    if not study.events:
        return None
    names = list(study.names)
    data = read_chunks(folder, n_chunks, columns=names + list(study.events), verify=False)
    parts = []
    for e in study.events:
        flag = data[e].to_numpy()
        ok = np.isfinite(flag)   # runs without a value of the output are neither
        parts.append(regional_sensitivity(data.loc[ok, names], flag[ok] == 1.0, event=e))
    return pd.concat(parts, ignore_index=True)


def rsa_sections(result):
    """The report's section on rsa.csv, with one CDF figure per event."""
    from matplotlib.figure import Figure

    from ..figures import save_figure
    from ..figures.reliability import plot_event_cdfs
    table, sample, study = result.tables.get("rsa"), result.sample, result.study
    if table is None or sample is None:
        return []
    sec = Section("Regional sensitivity of the events (Monte Carlo filtering)",
                  text=("For each event, each input's two-sample Kolmogorov-Smirnov distance "
                        "(ks) between its values in the runs inside and outside the event, "
                        "on all runs. A large ks with a small p-value marks an input that "
                        "decides the event. The figures show the two CDFs on the first "
                        f"{len(sample):,} runs."),
                  tables=[("rsa.csv", table)])
    names = list(study.names)
    for e, ev in study.events.items():
        cols = 4 if len(names) > 4 else len(names)
        rows = -(-len(names) // cols)
        fig = Figure(figsize=(3.2 * cols, 2.6 * rows))
        axes = fig.subplots(rows, cols, squeeze=False).ravel()
        for ax, name in zip(axes, names):
            plot_event_cdfs(sample, name, e, ax=ax)
            ks = table[(table["event"] == e) & (table["parameter"] == name)]["ks"]
            ax.set_title(f"{name}: ks = {float(ks.iloc[0]):.3f}", fontsize="small")
        for ax in axes[len(names):]:
            ax.set_visible(False)
        save_figure(axes[0], result.out_dir / f"rsa_{e}.png")
        top = table[table["event"] == e].sort_values("ks", ascending=False).head(3)
        sec.figures.append((f"rsa_{e}.png", f"{e} ({ev.describe()}): CDFs inside and "
                            "outside; largest ks: " + ", ".join(
                                f"{r.parameter} {r.ks:.3f}" for r in top.itertuples())))
    return [sec]
