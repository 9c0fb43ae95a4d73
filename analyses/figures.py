"""Figures of the studies, drawn with matplotlib's Agg backend (no display needed).

Each ``plot_*`` function takes what a study returns (its summary, curves or
tables, as the function's docstring names them) and a path, and writes one
PNG there through the atomic write (a reader never sees half an image); it
draws from the result only, never reads a dataset. Panels are labelled with
the names the results use: the arms' names (:class:`analyses.adaptation.Arm`)
and the grounds'.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from puppy_data.tempfiles import atomic_path  # noqa: E402

from .adaptation import arm_variant, learning_arms  # noqa: E402

_LABELS = {
    "gait|sensors": "gait | sensors\n(grounds pooled)",
    "ground|sensors": "ground | sensors\n(gaits pooled)",
    "ground|sensors+gait": "ground | sensors + gait",
    "ground|sensors+gait2": "ground | sensors + 2 gaits",
    "ground|sensors+gait3": "ground | sensors + 3 gaits",
    "ground|sensors+gait epochwise": "ground | sensors + gait,\nepochwise (beyond the paper)",
    "ground|sensors+gait2 epochwise": "ground | sensors + 2 gaits,\nepochwise (beyond the paper)",
    "ground|sensors+gait3 epochwise": "ground | sensors + 3 gaits,\nepochwise (beyond the paper)",
    "ground|esmc-likelihood 1": "ground | eSMC likelihood,\n1 epoch (beyond the paper)",
    "ground|esmc-likelihood 2": "ground | eSMC likelihood,\n2 epochs (beyond the paper)",
    "ground|esmc-likelihood 3": "ground | eSMC likelihood,\n3 epochs (beyond the paper)",
}
_COLOURS = {"stratified": "#1f77b4", "grouped": "#ff7f0e", "paper": "#7f7f7f"}


def _save(fig, path: str | os.PathLike[str], *, dpi: int) -> None:
    """Write the figure as PNG atomically (a reader never sees half an image), and close it."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
    finally:
        plt.close(fig)


def plot_fig2(results: pd.DataFrame, paper: pd.DataFrame, path: str | os.PathLike[str], *,
              title: str = "Classification accuracy with action context (cf. the paper's Fig. 2, simulator)") -> None:
    """Horizontal bars per condition, top to bottom as in the paper's Fig. 2.

    For each condition: our mean accuracy per CV scheme (error bar: the
    spread, across folds or across gaits/sequences), the paper's figure in
    grey, a diamond at the best gait (sequence) and a tick at chance level;
    where the rows have a label-permutation null, its 95% ranges of the
    mean (red) and of the best (black), drawn as thin ranges over the bar.

    Parameters
    ----------
    results : DataFrame
        :func:`analyses.classification.classification_study`'s rows.
    paper : DataFrame
        :func:`analyses.paper_results.load_paper_results`'s rows.
    path : path-like
        The PNG to write.
    """
    conditions = [c for c in _LABELS if c in set(results["condition"])]
    schemes = [s for s in ("stratified", "grouped") if s in set(results["cv"])]
    series = schemes + ["paper"]
    height = 0.8 / len(series)
    fig, ax = plt.subplots(figsize=(8.5, 1.6 + 1.0 * len(conditions)))
    once = _first_use()
    for i, condition in enumerate(conditions):
        for j, name in enumerate(series):
            y = i + (j - (len(series) - 1) / 2) * height
            bar = (_fig2_paper(ax, paper, condition, y) if name == "paper"
                   else _fig2_ours(ax, results, condition, name, y, height, once))
            if bar is not None:
                _fig2_bar(ax, name, y, height, once, *bar)
    ax.set_yticks(range(len(conditions)), [_LABELS[c] for c in conditions], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlim(0, 1.08)
    ax.set_xlabel("accuracy (mean; error bar: spread across folds or across gaits/sequences)")
    ax.set_title(title, fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    fig.legend(fontsize=7, loc="lower center", ncol=4, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    _save(fig, path, dpi=120)


def _first_use():
    """A function that gives a legend label the first time it is asked for it, then None (one entry each)."""
    used: set[str] = set()

    def once(label: str) -> str | None:
        if label in used:
            return None
        used.add(label)
        return label
    return once


def _fig2_paper(ax, paper: pd.DataFrame, condition: str, y: float) -> tuple | None:
    """The paper's (mean, spread, best, chance) accuracy of ``condition``; None, with a note drawn at ``y``,
    when the paper does not give it."""
    rows = paper[paper["condition"] == condition]
    if rows.empty:
        note = ("not in the paper" if "esmc" in condition or "epochwise" in condition
                else "not stated in the paper's text")
        ax.text(0.01, y, note, va="center", fontsize=7, color="0.4")
        return None
    return rows["accuracy_mean"].iloc[0], None, rows["best_accuracy"].iloc[0], np.nan


def _fig2_ours(ax, results: pd.DataFrame, condition: str, scheme: str, y: float, height: float,
               once) -> tuple | None:
    """Our (mean, spread, best, chance) accuracy of ``condition`` under the CV ``scheme`` (None without a row),
    after drawing at ``y`` the permutation null's 95% ranges of the mean and of the best where the row has them."""
    rows = results[(results["condition"] == condition) & (results["cv"] == scheme)]
    if rows.empty:
        return None
    r = rows.iloc[0]
    best = np.nan if r["best_group"] == "all" else r["best_accuracy"]  # one group: no best to mark
    for what, colour, label in (("mean", "crimson", "mean with shuffled grounds (95%)"),
                                ("best", "k", "best with shuffled grounds (95%)")):
        low, high = r.get(f"null_{what}_low", np.nan), r.get(f"null_{what}_high", np.nan)
        if np.isfinite(low) and np.isfinite(high):
            ax.plot([low, high], [y + height * 0.25] * 2, color=colour, lw=1.2, marker="|",
                    markersize=7, label=once(label))
    return r["accuracy_mean"], r["accuracy_std"], best, r["chance"]


def _fig2_bar(ax, name: str, y: float, height: float, once, mean: float, spread: float | None, best: float,
              chance: float) -> None:
    """One bar of Fig. 2 at ``y`` (accuracies as shares): the mean with its spread, the best, the chance level."""
    err = spread if spread is not None and np.isfinite(spread) else 0.0
    if np.isfinite(mean):
        ax.barh(y, mean, height=height * 0.9, color=_COLOURS[name],
                label=once("paper (simulator)" if name == "paper" else f"ours, {name} CV"),
                xerr=err or None, error_kw={"elinewidth": 0.8, "capsize": 2})
        ax.text(min(mean + err, 1.0) + 0.01, y, f"{100 * mean:.1f}%", va="center", fontsize=7)
    if np.isfinite(best):
        ax.plot(best, y, marker="D", color="k", markersize=4, linestyle="none",
                label=once("best gait (sequence)"))
    if np.isfinite(chance):
        ax.plot([chance, chance], [y - height / 2, y + height / 2], color="crimson", lw=1.2,
                label=once("chance (majority class)"))


def plot_fig3(summary: dict, curves: dict, path: str | os.PathLike[str], *,
              title: str = "Value and gait selection over time (cf. the paper's Fig. 3, simulator)") -> None:
    """One panel per ground and learning arm: smoothed gait-selection frequencies above the abscissa, the value below.

    As the paper's Fig. 3: coloured frequency curves of the eSMC agent's
    choices, its value in black under the axis; here also the random agent's
    value on the same ground (grey, dashed) as the baseline, valued by the
    arm's own reading of the irregularity. A row per ground, a column per
    arm (:class:`analyses.adaptation.Arm`). The value axis is clipped at the
    eSMC curve's level after its first smoothing window, as the paper clips
    the initially low values.

    Parameters
    ----------
    summary, curves
        What :func:`analyses.adaptation.adaptation_study` returns.
    path : path-like
        The PNG to write.
    """
    grounds = list(curves)
    arms = learning_arms(summary)
    fig, axes = plt.subplots(len(grounds), len(arms), figsize=(6.2 * len(arms), 3.4 * len(grounds)), squeeze=False)
    gaits = sorted({c.removeprefix("freq_") for by in curves.values() for df in by.values()
                    for c in df.columns if c.startswith("freq_")})
    colours = _colours(gaits)
    for row, ground in zip(axes, grounds):
        for ax, arm in zip(row, arms):
            if arm in curves[ground]:
                _fig3_panel(ax, summary, curves[ground], ground, arm, gaits, colours)
            else:
                ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(3 * len(arms), len(labels)), fontsize=8,
               frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    _save(fig, path, dpi=110)


def _fig3_panel(ax, summary: dict, curves: dict, ground: str, arm: str, gaits: list[str], colours: dict) -> None:
    """One panel of Fig. 3: ``arm``'s gait frequencies and value on ``ground`` (``curves``: that ground's),
    and its baseline's value."""
    baseline = summary["parameters"]["baseline"]
    span = summary["parameters"]["span_epochs"]
    esmc = curves[arm]
    x = esmc["epoch"].to_numpy()
    for gait in gaits:
        ax.plot(x, esmc[f"freq_{gait}"], color=colours[gait], lw=1.2, label=gait.replace("_", " "))
    ax.plot(x, esmc["value_smooth"], color="black", lw=1.8, label="value (eSMC agent)")
    entry = summary["grounds"][ground]
    base = entry.get("baselines", {}).get(arm, baseline)  # valued by the arm's reading
    random = curves.get(base)
    if random is not None:
        ax.plot(random["epoch"].to_numpy(), random["value_smooth"], color="0.5", lw=1.4, ls="--",
                label=f"value ({baseline} agent)")
    ax.axhline(0, color="0.3", lw=0.6)
    settled = esmc["value_smooth"].to_numpy()[min(span // 2, len(esmc) - 1):]
    low = np.nanmin(settled) if np.isfinite(settled).any() else -1.0
    if random is not None and np.isfinite(random["value_smooth"]).any():
        low = min(low, float(np.nanmin(random["value_smooth"])))
    ax.set_ylim(low - 0.05, max(0.6, float(np.nanmax(esmc[[f"freq_{g}" for g in gaits]].to_numpy())) + 0.05))
    ax.set_xlim(0, x.max() if len(x) else 1)
    ax.set_title(f"{ground}, {arm_variant(arm)}: last-window value "
                 f"{entry[arm]['last_mean_value']:.3f}"
                 + (f" ({baseline} {entry[base]['last_mean_value']:.3f})" if base in entry else ""),
                 fontsize=9)
    ax.set_xlabel("epoch")
    ax.set_ylabel("selection frequency / value")


def plot_random_valued(summary: dict, curves: dict, path: str | os.PathLike[str], *,
                       title: str = "Decisions whose chosen gait had a random value (companion of Fig. 3)") -> None:
    """One panel per ground: for each eSMC arm, the smoothed share of its decisions whose chosen action's
    expected value was a random one, over the epochs (calibration left out)."""
    grounds = list(curves)
    arms = learning_arms(summary)
    fig, axes = _ground_panels(len(grounds), (6.0, 3.0))
    colours = _colours(arms)
    for ax, ground in zip(axes.flat, grounds):
        for arm in arms:
            c = curves[ground].get(arm)
            if c is None or not c["random_valued"].notna().any():
                continue
            share = summary["grounds"][ground][arm].get("last_random_valued_share", np.nan)
            ax.plot(c["epoch"], c["random_valued_smooth"], color=colours[arm], lw=1.5,
                    label=f"{arm_variant(arm)} (last window {100 * share:.0f}%)")
        ax.set_ylim(0, 1)
        ax.set_xlabel("epoch")
        ax.set_ylabel("share of decisions")
        ax.set_title(ground, fontsize=9)
        ax.legend(fontsize=7)
    _finish_panels(fig, axes, len(grounds), title, path)


def plot_agents(summary: dict, curves: dict, path: str | os.PathLike[str], *,
                title: str = "Value over time of every agent (beyond the paper's Fig. 3)") -> None:
    """One panel per ground: each arm's smoothed value over its epochs, labelled with its last-window
    mean and 95% interval (:func:`analyses.compare_agents.compare_agents`)."""
    grounds = list(curves)
    arms = sorted({arm for by in curves.values() for arm in by})
    colours = _colours(arms)
    fig, axes = _ground_panels(len(grounds), (6.4, 3.4))
    for ax, ground in zip(axes.flat, grounds):
        entry = summary["grounds"][ground]
        for arm, c in curves[ground].items():
            s = entry[arm]
            low, high = s["last_ci95"]
            ax.plot(c["epoch"], c["value_smooth"], color=colours[arm], lw=1.5,
                    label=f"{arm}: {s['last_mean_value']:.3f} [{low:.3f}, {high:.3f}]")
        ax.set_xlabel("epoch")
        ax.set_ylabel("value (smoothed)")
        ax.set_title(f"{ground} (last-window mean, 95% CI)", fontsize=9)
        ax.legend(fontsize=7)
    _finish_panels(fig, axes, len(grounds), title, path)


def _colours(names) -> dict:
    """A colour per name: tab10's, or tab20's for more than ten names (repeating beyond twenty)."""
    names = list(names)
    palette = plt.get_cmap("tab10" if len(names) <= 10 else "tab20").colors
    return {name: palette[k % len(palette)] for k, name in enumerate(names)}


def _ground_panels(n: int, size_in: tuple[float, float]):
    """A figure of one panel per ground, two columns (one for a single ground); ``size_in`` per panel."""
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    return plt.subplots(rows, cols, figsize=(size_in[0] * cols, size_in[1] * rows), squeeze=False)


def _finish_panels(fig, axes, n: int, title: str, path: str | os.PathLike[str]) -> None:
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)


def plot_confusion(matrices: dict[str, pd.DataFrame], path: str | os.PathLike[str], *,
                   title: str = "Confusion matrices (rows: true, columns: predicted; shares of each true class)") -> None:
    """One panel per condition: a row-normalised confusion matrix with the share in each cell.

    Parameters
    ----------
    matrices : dict of condition name to DataFrame
        Counts, index the true labels and columns the predicted ones
        (:func:`analyses.classification.confusion_matrices`).
    """
    n = len(matrices)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 4.4), squeeze=False)
    for ax, (condition, counts) in zip(axes.flat, matrices.items()):
        shares = counts.div(counts.sum(axis=1).replace(0, np.nan), axis=0).fillna(0.0)
        ax.imshow(shares.to_numpy(), vmin=0, vmax=1, cmap="Blues")
        labels = [str(c).replace("_", " ") for c in shares.columns]
        ax.set_xticks(range(len(labels)), labels, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(labels)), [str(c).replace("_", " ") for c in shares.index], fontsize=7)
        for i in range(shares.shape[0]):
            for j in range(shares.shape[1]):
                v = shares.iat[i, j]
                ax.text(j, i, f"{100 * v:.0f}", ha="center", va="center", fontsize=6,
                        color="white" if v > 0.5 else "black")
        accuracy = np.trace(counts.to_numpy()) / max(counts.to_numpy().sum(), 1)
        ax.set_title(f"{_LABELS.get(condition, condition).replace(chr(10), ' ')}\naccuracy {100 * accuracy:.1f}%",
                     fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)


def plot_feature_distributions(feats: pd.DataFrame, gait: str, path: str | os.PathLike[str]) -> None:
    """Histograms of the ten features per ground, for the epochs of one gait (discarded ones left out)."""
    from puppy_models.features import FEATURES

    data = feats[(feats["gait"] == gait) & ~feats["discarded"].astype(bool)]
    grounds = sorted(data["ground"].astype(str).unique())
    fig, axes = plt.subplots(2, 5, figsize=(15, 5.6))
    colours = _colours(grounds)
    for ax, feature in zip(axes.flat, FEATURES):
        values = data[feature.name].dropna()
        if values.empty:
            ax.axis("off")
            continue
        bins = np.linspace(values.quantile(0.01), values.quantile(0.99), 30)
        for ground in grounds:
            v = data.loc[data["ground"] == ground, feature.name].dropna()
            ax.hist(v, bins=bins, histtype="step", lw=1.4, density=True, color=colours[ground], label=ground)
        ax.set_title(f"{feature.name} ({feature.unit})", fontsize=8)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(f"Feature distributions per ground, gait {gait} ({len(data)} epochs)", fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)


def plot_trajectories(paths: dict[str, pd.DataFrame], arena_half_m: float, path: str | os.PathLike[str]) -> None:
    """The trunk's path in the arena for each run (``pos_x``, ``pos_y`` in m), one colour per run."""
    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    for name, xy in paths.items():
        ax.plot(xy["pos_x"], xy["pos_y"], lw=0.7, label=name)
        ax.plot(xy["pos_x"].iloc[:1], xy["pos_y"].iloc[:1], "k.", ms=5)
    ax.add_patch(plt.Rectangle((-arena_half_m, -arena_half_m), 2 * arena_half_m, 2 * arena_half_m, fill=False,
                               lw=1.5, color="0.3"))
    ax.set_aspect("equal")
    ax.set_xlim(-arena_half_m - 0.5, arena_half_m + 0.5)
    ax.set_ylim(-arena_half_m - 0.5, arena_half_m + 0.5)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Trunk trajectories in the walled arena (dots: starts)", fontsize=9)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1))
    fig.tight_layout()
    _save(fig, path, dpi=110)


def plot_recognition_path(epochs: pd.DataFrame, layout: dict, path: str | os.PathLike[str], *,
                          title: str = "") -> None:
    """The robot's path over a mixed arena, coloured by the true ground (left) and the recognised one (right).

    Parameters
    ----------
    epochs : DataFrame
        One run's epochs in order, with ``x_m``, ``y_m`` (the trunk's mean
        position in the epoch, m), ``ground_under`` and ``recognised``
        (:func:`analyses.recognition.recognize`).
    layout : dict
        The arena's layout as the run records it (``parameters.ground``:
        ``tile_m``, ``tiles``, rows north to south, each west to east).
    """
    tiles, tile = layout["tiles"], float(layout["tile_m"])
    grounds = sorted({g for row in tiles for g in row} | set(epochs["ground_under"].astype(str))
                     | set(epochs["recognised"].astype(str)))
    colours = _colours(grounds)
    half_x, half_y = len(tiles[0]) * tile / 2, len(tiles) * tile / 2
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 5.6))
    for ax, column, label in ((axes[0], "ground_under", "true ground"), (axes[1], "recognised", "recognised ground")):
        for r, row in enumerate(tiles):
            for c, ground in enumerate(row):
                ax.add_patch(plt.Rectangle((-half_x + c * tile, half_y - (r + 1) * tile), tile, tile,
                                           color=colours[ground], alpha=0.18, lw=0))
        ax.plot(epochs["x_m"], epochs["y_m"], color="0.6", lw=0.3, zorder=1)
        for ground in grounds:
            at = epochs[epochs[column].astype(str) == ground]
            ax.scatter(at["x_m"], at["y_m"], s=2, color=colours[ground], label=ground, zorder=2, linewidths=0)
        ax.plot(epochs["x_m"].iloc[:1], epochs["y_m"].iloc[:1], "k*", ms=8, zorder=3)
        ax.set_aspect("equal")
        ax.set_xlim(-half_x, half_x)
        ax.set_ylim(-half_y, half_y)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        right = (epochs["ground_under"].astype(str) == epochs["recognised"].astype(str)).mean()
        ax.set_title(f"coloured by the {label}" + ("" if column == "ground_under" else
                                                    f" (right in {100 * right:.0f}% of the epochs)"), fontsize=9)
    axes[1].legend(fontsize=7, markerscale=4, loc="upper left", bbox_to_anchor=(1.01, 1))
    fig.suptitle(title or "The robot's path over the arena, one dot per epoch (tiles shaded by ground; star: start)",
                 fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi=110)


#: The ground-aware study's two agents: their colours and their names in the legends.
_PAIR_COLOURS = {"blind": "#1f77b4", "aware": "#d62728"}
_PAIR_NAMES = {"blind": "eSMC (one model)", "aware": "eSMC, a model per recognised ground"}


def plot_ground_aware(summary: dict, tables: dict, path: str | os.PathLike[str]) -> None:
    """Per mixed arena (one row): value over time of the blind and the aware eSMC agent (window means over
    the seeds with 95% intervals, each run's smoothed curve thin), last-window value per ground under the
    robot, the difference aware - blind per tile of the arena, and the gaits each agent chose most per
    ground (:func:`analyses.ground_aware.ground_aware_study`)."""
    arenas = list(summary["arenas"])
    fig, axes = plt.subplots(len(arenas), 4, figsize=(20, 4.4 * len(arenas)), squeeze=False,
                             gridspec_kw={"width_ratios": [1.6, 1, 0.9, 1.2]})
    for row, arena in zip(axes, arenas):
        entry = summary["arenas"][arena]
        _pair_over_time(row[0], arena, entry, tables[arena], summary["parameters"]["window_epochs"])
        _pair_by_ground(row[1], entry, summary["parameters"]["last_epochs"])
        _pair_by_tile(fig, row[2], entry)
        _pair_gaits(row[3], entry)
    fig.tight_layout()
    _save(fig, path, dpi=110)


def _pair_over_time(ax, arena: str, entry: dict, tables: dict, window: int) -> None:
    """Each agent's window means over the seeds with 95% intervals (``window`` epochs) and each run smoothed."""
    for agent in ("blind", "aware"):
        for t in tables[agent]:
            ax.plot(t["epoch"], t["value_smooth"], color=_PAIR_COLOURS[agent], lw=0.6, alpha=0.5)
        w = [x for x in entry["windows"][agent] if x["mean"] is not None]
        centre = np.array([x["start_epoch"] + window / 2 for x in w])
        mean = np.array([x["mean"] for x in w])
        # clipped at 0: a window of one bootstrap block resamples to its mean, give or take rounding
        err = np.clip(np.array([[x["mean"] - x["ci95"][0], x["ci95"][1] - x["mean"]] for x in w]).T, 0, None)
        ax.errorbar(centre, mean, yerr=err, fmt="o-", ms=3, lw=1.2, capsize=2, color=_PAIR_COLOURS[agent],
                    label=f"{_PAIR_NAMES[agent]} ({len(tables[agent])} seeds)")
    ax.set_xlabel("epoch")
    ax.set_ylabel("value")
    ax.set_title(f"{arena}: value, means of {window}-epoch windows over the seeds (95% intervals);\n"
                 "thin: each run smoothed", fontsize=9)
    ax.legend(fontsize=7)


def _pair_by_ground(ax, entry: dict, last: int) -> None:
    """Bars of each agent's mean value over the last ``last`` epochs per ground under the robot, 95% intervals."""
    grounds = list(entry["by_ground"])
    x = np.arange(len(grounds))
    for k, agent in enumerate(("blind", "aware")):
        stats = [entry["by_ground"][g][agent] for g in grounds]
        mean = np.array([np.nan if s["mean"] is None else s["mean"] for s in stats])
        low = np.array([np.nan if s["ci95"][0] is None else s["ci95"][0] for s in stats])
        high = np.array([np.nan if s["ci95"][1] is None else s["ci95"][1] for s in stats])
        ax.bar(x + (k - 0.5) * 0.38, mean, 0.38, yerr=np.clip([mean - low, high - mean], 0, None), capsize=2,
               color=_PAIR_COLOURS[agent], label=_PAIR_NAMES[agent])
    ax.set_xticks(x, grounds, fontsize=8)
    ax.set_ylabel("value")
    ax.set_title(f"last {last} epochs, by the ground under the robot", fontsize=9)


def _pair_by_tile(fig, ax, entry: dict) -> None:
    """The arena's tiles coloured by the last window's mean value aware - blind, each labelled by its ground."""
    tiles = entry["tiles"]
    diff = np.full((len(tiles), len(tiles[0])), np.nan)
    for cell in entry["by_tile"]:
        if cell["blind"]["mean"] is not None and cell["aware"]["mean"] is not None:
            diff[cell["row"], cell["col"]] = cell["aware"]["mean"] - cell["blind"]["mean"]
    top = np.nanmax(np.abs(diff)) if np.isfinite(diff).any() else 1.0
    image = ax.imshow(diff, cmap="RdBu", vmin=-top, vmax=top)
    for cell in entry["by_tile"]:
        label = cell["ground"][:4] + ("" if np.isnan(diff[cell["row"], cell["col"]]) else
                                      f"\n{diff[cell['row'], cell['col']]:+.3f}")
        ax.text(cell["col"], cell["row"], label, ha="center", va="center", fontsize=6)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title("aware - blind per tile, last window\n(north up; blank: not visited by both)", fontsize=9)
    fig.colorbar(image, ax=ax, fraction=0.046, pad=0.04)


def _pair_gaits(ax, entry: dict) -> None:
    """A text panel: per ground and agent, the share of the last window's epochs and the most chosen gaits."""
    ax.axis("off")
    lines = []
    for g in entry["by_ground"]:
        for agent in ("blind", "aware"):
            s = entry["by_ground"][g][agent]
            top = ", ".join(f"{n.replace('_', ' ')} {100 * f:.0f}%" for n, f in s["most_chosen_gaits"].items())
            lines.append(f"{g:>10} {agent:>5} ({100 * s['share_of_epochs']:.0f}% of epochs): {top}")
    ax.text(0, 1, "most chosen gaits, last window\n\n" + "\n".join(lines), va="top", family="monospace",
            fontsize=6.5, transform=ax.transAxes)


__all__ = ["plot_confusion", "plot_feature_distributions", "plot_fig2", "plot_fig3", "plot_ground_aware",
           "plot_random_valued", "plot_recognition_path", "plot_trajectories"]
