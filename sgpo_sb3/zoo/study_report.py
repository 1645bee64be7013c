"""A study's report from its cell result files alone (no run folders needed): summary.json, summary.md, figures.

Every figure is over seeds: a cell's score is the mean return of its evaluation episodes. Tables give mean +/- std
over seeds (population std) with the 95% Student-t interval of the mean (from 3 seeds), and the interquartile mean
only where the 25% trimming removes seeds (4 seeds and more: at 3 the IQM is the mean). The latent-rule comparison
pairs rules on the same frozen base and episodes (steer - zero per seed, its t-interval, the share of seeds won);
independent methods are compared by Welch's t-interval and the probability of improvement P(X > Y) over pairs of
seeds (ties count one half). The paper's orderings are judged by one rule (:func:`verdict`) on the interval of their
difference (:func:`claims`), unadjusted, and beside it after Holm's adjustment over the report's claims. Across
tasks, rliable's IQM of GenPO-normalised scores and probability of improvement, with stratified bootstrap intervals
(:func:`aggregate_across_tasks`).
"""

import json
import textwrap
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from sgpo_sb3.common.extras import require
from sgpo_sb3.steer.steer_genpo import LATENT_RULES
from sgpo_sb3.zoo.study import VALIDATED_RULE, Study, cell_result_path, load_study

INTERVAL_MIN_SEEDS = 3
IQM_TRIM = 0.25
BOOTSTRAP_REPS = 2000
BOOTSTRAP_SEED = 0  # each interval drawn from its own generator with this seed: a report recomputes to the same digits


PPO_NAMES = {"ppo": "PPO", "ppo_zoo": "PPO rl-zoo3"}  # the two PPO baselines, as the tables name them


def _steps(n: int) -> str:
    return f"{n / 1e6:g}M" if n >= 1_000_000 else f"{n / 1e3:g}k"


def _settings_text(settings: dict[str, Any]) -> str:
    return ", ".join(f"{key}={value}" for key, value in sorted(settings.items()))


def method_label(cell: dict[str, Any], rule: str, steps: int | None = None) -> str:
    """Table row of one (cell, rule): ``PPO (150k)``, ``GenPO-zero (100k)``, ``SteerGenPO (100k+50k) latent_init_std=0.1``.

    Budgets are the planned ones (a run ends at the first full rollout past its budget).
    """
    settings = f" {_settings_text(cell['settings'])}" if cell["settings"] else ""
    budget = int(cell["config"]["n_timesteps"])
    if cell["method"] in PPO_NAMES:
        return f"{PPO_NAMES[cell['method']]} ({_steps(steps or budget)}){settings}"
    if cell["method"] == "genpo":
        return f"GenPO-{rule} ({_steps(budget)}){settings}"
    base_budget = int(cell.get("base_n_timesteps") or cell["total_env_steps"] - cell["env_steps"])
    budgets = f"{_steps(base_budget)}+{_steps(budget)}"
    name = {"steer": "SteerGenPO", VALIDATED_RULE: "SteerGenPO validated"}.get(rule, f"base GenPO-{rule}")
    return f"{name} ({budgets}){settings}"


def load_cells(study: Study, results_folder: Path) -> list[dict[str, Any]]:
    """The result files of the study's finished cells, in the study's cell order."""
    found = []
    for cell in study.cells:
        path = cell_result_path(results_folder, cell)
        if path.is_file():
            found.append(json.loads(path.read_text()))
    return found


def _final_scores(cells: list[dict[str, Any]]) -> dict[str, dict[str, dict[int, float]]]:
    """label -> task -> seed -> score, the headline comparison: PPO at each budget, GenPO-zero, SteerGenPO's steer."""
    scores: dict[str, dict[str, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))
    for cell in cells:
        if cell["method"] in PPO_NAMES:
            scores[method_label(cell, "deterministic")][cell["task"]][cell["seed"]] = cell["eval"]["deterministic"]["mean"]
            for steps, figures in cell["eval_at"].items():
                scores[method_label(cell, "deterministic", int(steps))][cell["task"]][cell["seed"]] = figures["deterministic"][
                    "mean"
                ]
        elif cell["method"] == "genpo":
            for rule in ("zero", "random"):
                scores[method_label(cell, rule)][cell["task"]][cell["seed"]] = cell["eval"][rule]["mean"]
        else:
            for rule in ("steer", VALIDATED_RULE):
                if rule in cell["eval"]:
                    scores[method_label(cell, rule)][cell["task"]][cell["seed"]] = cell["eval"][rule]["mean"]
    return scores


def iqm(values: list[float]) -> float | None:
    """The interquartile mean (25%-trimmed, as rliable defines it), or None where trimming removes no seed (n < 4)."""
    if int(IQM_TRIM * len(values)) < 1:
        return None
    trim_mean = require("scipy.stats", "report", "sgpo study --report").trim_mean

    return float(trim_mean(np.asarray(values, dtype=np.float64), IQM_TRIM))


def _t_distribution():
    return require("scipy.stats", "report", "sgpo study --report").t


def mean_interval(values: list[float]) -> tuple[float, float] | None:
    """95% Student-t interval of the mean over seeds, mean ± t(0.975, n - 1) s / sqrt(n) with s the sample std, or None
    below 3 seeds. Exact for normal scores at every n (the coverage test simulates it); the percentile bootstrap it
    replaces covers far less than 95% at 3 to 5 seeds (at 3 it is the seeds' own range)."""
    if len(values) < INTERVAL_MIN_SEEDS:
        return None
    x = np.asarray(values, dtype=np.float64)
    half = float(_t_distribution().ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)))
    return float(x.mean() - half), float(x.mean() + half)


def _welch(x: list[float], y: list[float]) -> tuple[float, float, float]:
    """(mean(x) - mean(y), its standard error, Welch-Satterthwaite degrees of freedom) for independent samples."""
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    se = float(np.sqrt(va + vb))
    dof = float((va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))) if se > 0 else float(len(a) + len(b) - 2)
    return float(a.mean() - b.mean()), se, dof


def probability_of_improvement(x: list[float], y: list[float]) -> float:
    """P(X > Y) over every pair of a seed of X and a seed of Y, ties counting one half."""
    a, b = np.asarray(x, dtype=np.float64)[:, None], np.asarray(y, dtype=np.float64)[None, :]
    return float(np.mean((a > b) + 0.5 * (a == b)))


def difference_interval(x: list[float], y: list[float]) -> tuple[float, float] | None:
    """95% Welch t-interval of mean(x) - mean(y) for independent runs (unequal variances), or None where either side
    has fewer than 3 seeds."""
    if min(len(x), len(y)) < INTERVAL_MIN_SEEDS:
        return None
    difference, se, dof = _welch(x, y)
    half = float(_t_distribution().ppf(0.975, dof) * se)
    return difference - half, difference + half


def p_value(x: list[float], y: list[float] | None = None) -> float | None:
    """Two-sided p-value of mean(x) = 0 (paired differences: one-sample t-test) or of mean(x) = mean(y) (independent:
    Welch's test); None below 3 seeds a side. A zero spread gives 0 for a non-zero mean, 1 otherwise."""
    if len(x) < INTERVAL_MIN_SEEDS or (y is not None and len(y) < INTERVAL_MIN_SEEDS):
        return None
    if y is None:
        a = np.asarray(x, dtype=np.float64)
        difference, se, dof = float(a.mean()), float(a.std(ddof=1) / np.sqrt(len(a))), float(len(a) - 1)
    else:
        difference, se, dof = _welch(x, y)
    if se == 0:
        return 0.0 if difference != 0 else 1.0
    return float(2 * _t_distribution().sf(abs(difference) / se, dof))


def holm(p_values: list[float | None]) -> list[float | None]:
    """Holm's step-down adjustment of a family of p-values (None entries are left out of the family and stay None):
    a claim holds at the family-wise 5% level where its adjusted p-value is below 0.05."""
    indexed = sorted((p, i) for i, p in enumerate(p_values) if p is not None)
    adjusted: list[float | None] = [None] * len(p_values)
    running = 0.0
    for rank, (p, index) in enumerate(indexed):
        running = max(running, min(1.0, (len(indexed) - rank) * p))
        adjusted[index] = running
    return adjusted


def verdict(interval: tuple[float, float] | None) -> str:
    """The rule every claim is judged by: ``holds`` where the 95% interval of (claimed better - worse) lies above 0,
    ``reversed`` where it lies below, ``not shown`` where it holds 0, ``too few seeds`` below 3 seeds a side."""
    if interval is None:
        return "too few seeds"
    low, high = interval
    return "holds" if low > 0 else "reversed" if high < 0 else "not shown"


def _scores_at(cells: list[dict[str, Any]], steps: int) -> dict[int, float]:
    """seed -> a PPO method's deterministic score at ``steps`` env steps (its final evaluation or an ``eval_at`` one)."""
    found = {}
    for cell in cells:
        if int(cell["config"]["n_timesteps"]) == steps:
            found[cell["seed"]] = cell["eval"]["deterministic"]["mean"]
        elif str(steps) in cell["eval_at"]:
            found[cell["seed"]] = cell["eval_at"][str(steps)]["deterministic"]["mean"]
    return found


def claims(cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The paper's orderings, judged per task by :func:`verdict` on this study's cells.

    Paired on one frozen GenPO and the same episodes: zero > random (Table 9), steer > zero (Table 9; per stage-2
    variant). Independent runs, at equal env steps: GenPO-zero > each PPO at GenPO's budget, SteerGenPO > each PPO at
    GenPO's plus stage 2's (Table 1); a PPO without a score at that budget is left out. A claim on a steered
    controller names its stage-2 variant (``variant``; None on the others).
    """
    found: list[dict[str, Any]] = []

    def add(
        task: str,
        claim: str,
        ordering: str,
        better: dict[int, float],
        worse: dict[int, float],
        paired: bool,
        variant: str | None = None,
    ) -> None:
        if paired:
            seeds = sorted(set(better) & set(worse))
            gains = [better[seed] - worse[seed] for seed in seeds]
            interval = mean_interval(gains)
            entry: dict[str, Any] = {"seeds": len(seeds), "wins": int(sum(g > 0 for g in gains))}
            entry["difference"] = float(np.mean(gains))
            entry["p_value"] = p_value(gains)
        else:
            a, b = list(better.values()), list(worse.values())
            interval = difference_interval(a, b)
            entry = {"seeds": [len(a), len(b)], "difference": float(np.mean(a) - np.mean(b))}
            entry["probability_of_improvement"] = probability_of_improvement(a, b)
            entry["p_value"] = p_value(a, b)
        found.append(
            {"task": task, "claim": claim, "ordering": ordering, "variant": variant, "paired": paired, **entry}
            | {"ci95": None if interval is None else list(interval), "verdict": verdict(interval)}
        )

    by_task: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for cell in cells:
        by_task[cell["task"]][cell["method"]].append(cell)
    for task, methods in by_task.items():
        genpo = methods.get("genpo", [])
        zero = {c["seed"]: c["eval"]["zero"]["mean"] for c in genpo}
        if genpo:
            add(
                task,
                "GenPO: zero > random",
                "zero > random",
                zero,
                {c["seed"]: c["eval"]["random"]["mean"] for c in genpo},
                True,
            )
        variants: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for cell in methods.get("steergenpo", []):
            variants[method_label(cell, "steer")].append(cell)
        steered = {label: {c["seed"]: c["eval"]["steer"]["mean"] for c in members} for label, members in variants.items()}
        for label, members in variants.items():
            add(
                task,
                f"{label}: steer > zero",
                "steer > zero",
                steered[label],
                {c["seed"]: c["eval"]["zero"]["mean"] for c in members},
                True,
                label,
            )
            validated = {c["seed"]: c["eval"][VALIDATED_RULE]["mean"] for c in members if VALIDATED_RULE in c["eval"]}
            if validated:
                add(
                    task,
                    f"{label}: validated > zero",
                    "validated > zero",
                    validated,
                    {c["seed"]: c["eval"]["zero"]["mean"] for c in members},
                    True,
                    label,
                )
        for ppo_method, ppo_name in PPO_NAMES.items():
            ppo = methods.get(ppo_method, [])
            if not ppo:
                continue
            if genpo:
                steps = int(genpo[0]["config"]["n_timesteps"])
                at = _scores_at(ppo, steps)
                if at:
                    add(
                        task,
                        f"GenPO-zero > {method_label(ppo[0], 'deterministic', steps)}",
                        f"GenPO-zero > {ppo_name}",
                        zero,
                        at,
                        False,
                    )
            for label, members in variants.items():
                steps = int(members[0]["config"]["n_timesteps"]) + int(members[0]["base_n_timesteps"])  # planned budgets
                at = _scores_at(ppo, steps)
                if at:
                    ordering = f"SteerGenPO > {ppo_name}"
                    claim = f"{label} > {method_label(ppo[0], 'deterministic', steps)}"
                    add(task, claim, ordering, steered[label], at, False, label)
    return with_holm(found)


def with_holm(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each judged claim with its Holm-adjusted p-value (``p_holm``, over the whole list) and the verdict at the
    family-wise 5% level (``verdict_holm``)."""
    for entry, adjusted in zip(entries, holm([entry["p_value"] for entry in entries])):
        entry["p_holm"] = adjusted
        entry["verdict_holm"] = "too few seeds" if adjusted is None else entry["verdict"] if adjusted < 0.05 else "not shown"
    return entries


def _aggregate(values: list[float]) -> dict[str, Any]:
    figures: dict[str, Any] = {"mean": float(np.mean(values)), "std": float(np.std(values)), "seeds": len(values)}
    interval = mean_interval(values)
    if interval is not None:
        figures["mean_ci95"] = list(interval)
    trimmed = iqm(values)
    if trimmed is not None:
        figures["iqm"] = trimmed
    return figures


def latent_rule_pairs(cells: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """Per stage-2 variant and task: each rule over seeds, and steer - zero paired on the same base and episodes."""
    grouped: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for cell in cells:
        if cell["method"] == "steergenpo":
            grouped[method_label(cell, "steer")][cell["task"]].append(cell)
    table: dict[str, dict[str, dict[str, Any]]] = defaultdict(dict)
    for label, tasks in grouped.items():
        for task, members in tasks.items():
            entry: dict[str, Any] = {rule: _aggregate([c["eval"][rule]["mean"] for c in members]) for rule in LATENT_RULES}
            gains = [c["eval"]["steer"]["mean"] - c["eval"]["zero"]["mean"] for c in members]
            entry["steer_minus_zero"] = {
                **_aggregate(gains),
                "per_seed": {str(c["seed"]): round(g, 4) for c, g in zip(members, gains)},
                "wins": int(sum(g > 0 for g in gains)),
                "probability_of_improvement": float(np.mean([(g > 0) + 0.5 * (g == 0) for g in gains])),
                # the spread over one seed's evaluation episodes, mean over seeds: how steady each controller is
                "zero_episode_std": float(np.mean([c["eval"]["zero"]["std"] for c in members])),
                "steer_episode_std": float(np.mean([c["eval"]["steer"]["std"] for c in members])),
            }
            if all(VALIDATED_RULE in c["eval"] for c in members):  # the controller selected on validation, paired alike
                entry[VALIDATED_RULE] = _aggregate([c["eval"][VALIDATED_RULE]["mean"] for c in members])
                gains = [c["eval"][VALIDATED_RULE]["mean"] - c["eval"]["zero"]["mean"] for c in members]
                entry["validated_minus_zero"] = {
                    **_aggregate(gains),
                    "per_seed": {str(c["seed"]): round(g, 4) for c, g in zip(members, gains)},
                    "wins": int(sum(g > 0 for g in gains)),
                    "selected": {str(c["seed"]): c["eval"][VALIDATED_RULE]["selected"] for c in members},
                }
            # the actor's latent std at the end of stage 2, mean over seeds (cells from before it was recorded: None)
            stds = [c["final_latent_std"]["mean"] for c in members if c.get("final_latent_std")]
            entry["final_latent_std"] = float(np.mean(stds)) if len(stds) == len(members) else None
            table[label][task] = entry
    return table


REPORT_MODULES = ("scipy.stats", "matplotlib", "rliable")  # what a report needs: the `report` extra
AGGREGATE_REPS = 2000  # rliable's stratified bootstrap replications (seeded: a report recomputes to the same digits)


def aggregate_across_tasks(cells: list[dict[str, Any]]) -> dict[str, Any]:
    """Per stage-2 variant, across tasks (rliable, the library of rl-zoo3's ``plots`` extra): the IQM of each latent
    rule's GenPO-normalised score (0 = the task's GenPO-random mean, 1 = its GenPO-zero mean, over the variant's seeds)
    and the probability that the steered (and the validated) controller beats the zero latent, each with a 95%
    stratified bootstrap interval. rliable needs as many seeds on every task: tasks with fewer than the most are left
    out, and named."""
    library = require("rliable.library", "report", "sgpo study --report (aggregates across tasks)")
    metrics = require("rliable.metrics", "report", "sgpo study --report (aggregates across tasks)")
    grouped: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for cell in cells:
        if cell["method"] == "steergenpo":
            grouped[method_label(cell, "steer")][cell["task"]].append(cell)
    found: dict[str, Any] = {}
    for label, tasks in grouped.items():
        runs = max(len(members) for members in tasks.values())
        kept = sorted(task for task, members in tasks.items() if len(members) == runs)
        if len(kept) < 2 or runs < INTERVAL_MIN_SEEDS:
            continue
        rules = [rule for rule in (*LATENT_RULES, VALIDATED_RULE) if all(rule in c["eval"] for t in kept for c in tasks[t])]
        raw = {rule: np.array([[c["eval"][rule]["mean"] for c in tasks[t]] for t in kept]).T for rule in rules}
        low, high = raw["random"].mean(axis=0), raw["zero"].mean(axis=0)
        scale = np.where(high != low, high - low, 1.0)
        normalised = {rule: (scores - low) / scale for rule, scores in raw.items()}
        state = np.random.RandomState(BOOTSTRAP_SEED)
        points, intervals = library.get_interval_estimates(
            normalised, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=AGGREGATE_REPS, random_state=state
        )
        pairs = {f"{rule} > zero": (raw[rule], raw["zero"]) for rule in rules if rule in ("steer", VALIDATED_RULE)}
        poi_points, poi_intervals = library.get_interval_estimates(
            pairs, metrics.probability_of_improvement, reps=AGGREGATE_REPS, random_state=state
        )
        found[label] = {
            "tasks": kept,
            "left_out": sorted(set(tasks) - set(kept)),
            "seeds_per_task": runs,
            "iqm_normalised": {
                rule: {"iqm": float(points[rule][0]), "ci95": [float(v) for v in intervals[rule][:, 0]]} for rule in rules
            },
            "probability_of_improvement": {
                pair: {"p": float(np.ravel(poi_points[pair])[0]), "ci95": [float(v) for v in np.ravel(poi_intervals[pair])]}
                for pair in pairs
            },
        }
    return found


def _validated_lines(summary: dict[str, Any], tasks: list[str]) -> list[str]:
    """summary.md's table of the stage 2 selected on validation (``methods.steergenpo.validation``), where cells have it."""
    rows = []
    for label, per_task in summary["latent_rules"].items():
        for task in tasks:
            entry = per_task.get(task, {})
            if "validated_minus_zero" not in entry:
                continue
            gain, d = entry["validated_minus_zero"], _decimals(entry["zero"]["mean"])
            interval = " [{:+.{d}f}, {:+.{d}f}]".format(*gain["mean_ci95"], d=d) if "mean_ci95" in gain else ""
            picks = ", ".join(
                f"{seed}: {'zero' if pick['rule'] == 'zero' else _steps(pick['steps'])}"
                for seed, pick in gain["selected"].items()
            )
            figures = " | ".join(_figure_text(entry[rule]) for rule in ("zero", "steer", VALIDATED_RULE))
            rows.append(
                f"| {label} | {task} | {figures} | {_spread_text(gain, d, '+')}{interval} | {gain['wins']}/{gain['seeds']} "
                f"| {picks} |"
            )
    if not rows:
        return []
    return [
        "",
        "## Stage 2 selected on validation",
        "",
        "validated: the controller `sgpo steer` deploys, the best of the zero latent (step 0) and every checkpoint on the "
        "validation episodes (reset seeds 900000 + i), evaluated on the study's own episodes; steer: the last model (the "
        "paper's recipe). validated − zero is paired per seed; selected: the checkpoint each seed's validation chose.",
        "",
        "| stage 2 | task | zero | steer (last) | validated | validated − zero [95% interval] | wins | selected |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]


def _aggregate_lines(aggregates: dict[str, Any]) -> list[str]:
    if not aggregates:
        return []
    lines = [
        "",
        "## Across tasks (rliable)",
        "",
        "IQM of GenPO-normalised scores (per task, 0 = GenPO-random's mean, 1 = GenPO-zero's mean) and the probability "
        "that a controller beats the zero latent on a task (averaged over tasks), with 95% stratified bootstrap intervals "
        f"({AGGREGATE_REPS} replications, seeded).",
        "",
        "| stage 2 | tasks | IQM per rule [95%] | P(rule > zero) [95%] |",
        "|---|---|---|---|",
    ]
    for label, entry in aggregates.items():
        iqm_text = "; ".join(
            f"{rule} {v['iqm']:.2f} [{v['ci95'][0]:.2f}, {v['ci95'][1]:.2f}]" for rule, v in entry["iqm_normalised"].items()
        )
        poi_text = "; ".join(
            f"{pair.split(' >')[0]} {v['p']:.2f} [{v['ci95'][0]:.2f}, {v['ci95'][1]:.2f}]"
            for pair, v in entry["probability_of_improvement"].items()
        )
        tasks = ", ".join(entry["tasks"]) + f" ({entry['seeds_per_task']} seeds each)"
        if entry["left_out"]:
            tasks += f"; left out (fewer seeds): {', '.join(entry['left_out'])}"
        lines.append(f"| {label} | {tasks} | {iqm_text} | {poi_text} |")
    return lines


def _std_cell(value: float | None) -> str:
    return " – |" if value is None else f" {value:.2f} |"


def final_return_table(cells: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """label -> task -> each seed's score (``per_seed``) and their aggregate: summary.json's ``final_return``."""
    return {
        label: {
            task: {"per_seed": {str(s): v for s, v in sorted(seeds.items())}, **_aggregate(list(seeds.values()))}
            for task, seeds in tasks.items()
        }
        for label, tasks in _final_scores(cells).items()
    }


def summarize(study: Study, cells: list[dict[str, Any]]) -> dict[str, Any]:
    final = final_return_table(cells)
    wall: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for cell in cells:
        wall[cell["method"]][cell["task"]].append(cell["wall_s"])
    improvement: dict[str, dict[str, dict[str, float]]] = defaultdict(lambda: defaultdict(dict))
    for label, tasks in final.items():
        if not label.startswith("SteerGenPO"):
            continue
        for task, figures in tasks.items():
            for other, other_tasks in final.items():
                if other != label and task in other_tasks:
                    mine, theirs = list(figures["per_seed"].values()), list(other_tasks[task]["per_seed"].values())
                    improvement[label][task][other] = probability_of_improvement(mine, theirs)
    return {
        "study": study.name,
        "spec": study.spec,
        "cells_done": len(cells),
        "cells_total": len(study.cells),
        "cells": [
            {
                key: cell[key]
                for key in (
                    "cell",
                    "task",
                    "method",
                    "seed",
                    "settings",
                    "env_steps",
                    "wall_s",
                    "total_env_steps",
                    "total_wall_s",
                    "episodes",
                    "base",
                )
            }
            | {key: cell.get(key) for key in ("final_latent_std", "cpu_model")}  # None in cells from before they were recorded
            | {
                "eval": {
                    rule: {k: f[k] for k in ("mean", "std", "episodes", "smoothness")} for rule, f in cell["eval"].items()
                },
                "eval_at": {
                    steps: {rule: {k: f[k] for k in ("mean", "std", "episodes")} for rule, f in rules.items()}
                    for steps, rules in cell["eval_at"].items()
                },
            }
            for cell in cells
        ],
        "final_return": final,
        "latent_rules": latent_rule_pairs(cells),
        "probability_of_improvement": improvement,
        "claims": claims(cells),
        "across_tasks": aggregate_across_tasks(cells),
        "time_to_ppo_return": time_to_reference(cells),
        "wall_s_mean": {method: {task: float(np.mean(v)) for task, v in tasks.items()} for method, tasks in wall.items()},
        "cpu_models": cpu_models(cells),
    }


def cpu_models(cells: list[dict[str, Any]]) -> dict[str, int]:
    """How many finished cells ran on each CPU model, most first; cells written before cells recorded it count under
    ``"not recorded"``. A resumed cell counts under the model that finished it."""
    counts = Counter(cell.get("cpu_model") or "not recorded" for cell in cells)
    return dict(sorted(counts.items(), key=lambda item: (-item[1], item[0])))


def _cpu_model_lines(models: dict[str, int]) -> list[str]:
    """A sentence under the wall-time table where the cells ran on more than one CPU model; none where on one."""
    if len(models) < 2:
        return []
    return [
        "",
        "The cells ran on more than one CPU model, so wall times compare only roughly across cells: "
        + ", ".join(f"{model} ({count} cell{'' if count == 1 else 's'})" for model, count in models.items())
        + ". Each cell's model is its result file's `cpu_model`.",
    ]


def time_to_reference(cells: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per task and method: the wall time (s, one thread) at which each seed's training curve first reaches the
    project PPO's final training return (its curves' last points, mean over seeds): ``per_seed`` (None where a seed
    never does), ``reached`` of ``seeds``, and ``mean`` over the seeds that reach it (None if none does). Per seed,
    not on the seed-mean curve: seeds' wall times differ, and a mean over the seeds still running at a time is one
    seed's curve once the others have ended."""
    groups = _curve_groups(cells)
    found: dict[str, dict[str, Any]] = {}
    for task, labels in groups.items():
        reference = [label for label in labels if label.startswith("PPO (")]
        if not reference:
            continue
        ppo = max(reference, key=lambda label: len(labels[label]))
        target = float(np.mean([curve["return"][-1] for curve in labels[ppo]]))
        found[task] = {"reference": ppo, "target_return": target, "wall_s": {}}
        for label, curves in labels.items():
            per_seed = [_first_reached(curve, target) for curve in curves]
            reached = [value for value in per_seed if value is not None]
            found[task]["wall_s"][label] = {
                "per_seed": per_seed,
                "reached": len(reached),
                "seeds": len(per_seed),
                "mean": float(np.mean(reached)) if reached else None,
            }
    return found


def _first_reached(curve: dict[str, Any], target: float) -> float | None:
    """The first wall time at which a training curve's return is at least ``target``, or None."""
    reached = np.flatnonzero(np.asarray(curve["return"]) >= target)
    return None if not len(reached) else float(curve["wall_s"][reached[0]])


def _curve_band(curves: list[dict[str, Any]], x_key: str, points: int = 60) -> tuple[np.ndarray, ...]:
    """The seeds' curves on one grid of ``x_key``, each seed inside its own range only (wall times differ between
    seeds): (grid, mean, min, max over seeds), NaN where no seed's range reaches, so the plotted line breaks there
    rather than joining the ranges of seeds that start late (stage-2 clocks begin where their bases ended)."""
    grid = np.linspace(min(c[x_key][0] for c in curves), max(c[x_key][-1] for c in curves), points)
    values = np.array(
        [
            np.where((grid >= c[x_key][0]) & (grid <= c[x_key][-1]), np.interp(grid, c[x_key], c["return"]), np.nan)
            for c in curves
        ]
    )
    covered = np.isfinite(values).any(axis=0)
    mean, low, high = np.full((3, grid.size), np.nan)
    mean[covered] = np.nanmean(values[:, covered], axis=0)
    low[covered], high[covered] = np.nanmin(values[:, covered], axis=0), np.nanmax(values[:, covered], axis=0)
    return grid, mean, low, high


def _decimals(magnitude: float) -> int:
    """One decimal for returns of 10 and more, three below (a goal task's returns are fractions of one)."""
    return 1 if abs(magnitude) >= 10 else 3


def _spread_text(figures: dict[str, Any], d: int, sign: str = "") -> str:
    """``mean ± std`` over seeds, or ``mean (1 seed)`` where one seed has no spread to give."""
    mean = f"{figures['mean']:{sign}.{d}f}"
    return f"{mean} (1 seed)" if figures.get("seeds", 2) == 1 else f"{mean} ± {figures['std']:.{d}f}"


def _figure_text(figures: dict[str, Any]) -> str:
    d = _decimals(figures["mean"])
    text = _spread_text(figures, d)
    if "mean_ci95" in figures:
        low, high = figures["mean_ci95"]
        text += f" [{low:.{d}f}, {high:.{d}f}]"
    if "iqm" in figures:
        text += f" (IQM {figures['iqm']:.{d}f})"
    return text


def _per_seed_lines(final_return: dict[str, dict[str, dict[str, Any]]], tasks: list[str]) -> list[str]:
    """summary.md's per-seed tables: one per task, a row per seed and a column per method of the final-return table,
    each cell's score, – where that seed's cell has not finished."""
    lines = ["", "## Per seed", "", "Each finished cell's score (mean return over its evaluation episodes), by seed."]
    for task in tasks:
        labels = [label for label, per_task in final_return.items() if task in per_task]
        if not labels:
            continue
        seeds = sorted({int(seed) for label in labels for seed in final_return[label][task]["per_seed"]})
        d = _decimals(max(abs(final_return[label][task]["mean"]) for label in labels))
        lines += ["", f"| {task}, seed | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
        for seed in seeds:
            scores = [final_return[label][task]["per_seed"].get(str(seed)) for label in labels]
            lines.append(f"| {seed} | " + " | ".join("–" if v is None else f"{v:.{d}f}" for v in scores) + " |")
    return lines


def _claim_lines(entries: list[dict[str, Any]]) -> list[str]:
    """summary.md's section of judged claims (:func:`claims`)."""
    if not entries:
        return []
    lines = [
        "",
        "## The paper's orderings, judged",
        "",
        "Difference = claimed better − worse: paired per seed on one frozen GenPO and the same episodes (mean of the "
        "per-seed differences, wins = seeds where it is > 0), or between independent runs at equal env steps (difference "
        "of the means, P = probability of improvement over pairs of seeds). Verdict by one rule: holds where the 95% "
        "interval (paired: Student t; independent: Welch) lies above 0, reversed where it lies below, not shown where it "
        "holds 0, too few seeds below 3 a side. The verdicts are unadjusted for the number of claims; the last column "
        "judges the same claims at the family-wise 5% level (Holm's adjustment over every claim of this table).",
        "",
        "| task | claim | difference [95% interval] | seeds | wins / P | verdict | p (Holm) | verdict (Holm) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for entry in entries:
        difference, seeds, record = _claim_figures(entry)
        holm_p = "–" if entry.get("p_holm") is None else f"{entry['p_holm']:.3f}"
        lines.append(
            f"| {entry['task']} | {entry['claim']} | {difference} | {seeds} | {record} | {entry['verdict']} | {holm_p} "
            f"| {entry.get('verdict_holm', '–')} |"
        )
    return lines


def _claim_figures(entry: dict[str, Any]) -> tuple[str, str, str]:
    """A judged claim's ``difference [95% interval]``, its seeds (``3`` paired, ``3 vs 2`` independent) and its record
    (``2/3`` wins paired, ``P = 0.67`` independent)."""
    d = _decimals(entry["difference"])
    interval = "" if entry["ci95"] is None else " [{:+.{d}f}, {:+.{d}f}]".format(*entry["ci95"], d=d)
    if entry["paired"]:
        return f"{entry['difference']:+.{d}f}{interval}", str(entry["seeds"]), f"{entry['wins']}/{entry['seeds']}"
    seeds = " vs ".join(map(str, entry["seeds"]))
    return f"{entry['difference']:+.{d}f}{interval}", seeds, f"P = {entry['probability_of_improvement']:.2f}"


def claims_side_by_side(studies: list[tuple[str, list[dict[str, Any]]]]) -> str:
    """claims.md: each paper ordering per task, judged on each study's cells (:func:`claims`), one column per study.

    ``studies`` is ``[(name, claims), ...]``; rows are every (ordering, task) any study judged, the first study's
    first; a study with several stage-2 variants judges ``steer > zero`` once per variant, each on its own line.
    """
    by_key: list[dict[tuple[str, str], list[dict[str, Any]]]] = []
    for _, entries in studies:
        keyed: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
        for entry in entries:
            keyed[entry["ordering"], entry["task"]].append(entry)
        by_key.append(keyed)
    names = [name for name, _ in studies]
    lines = [
        f"# The paper's orderings: {' beside '.join(f'`{name}`' for name in names)}",
        "",
        "Each cell: claimed better − worse, its 95% interval (paired: Student t; independent runs at equal env steps: "
        "Welch), seeds and wins (paired) or the probability of improvement (independent), and the verdict by the one rule "
        "of the study reports (holds where the interval lies above 0, reversed below, not shown where it holds 0, too "
        "few seeds below 3 a side). The verdicts are unadjusted for multiplicity; each study's summary.md also judges "
        "its claims after Holm's adjustment. Budgets differ between studies: each study's summary.md gives its own.",
    ]
    keys = list(dict.fromkeys(key for keyed in by_key for key in keyed))
    orderings, tasks = list(dict.fromkeys(k[0] for k in keys)), list(dict.fromkeys(k[1] for k in keys))
    lines += [
        "",
        f"## Verdicts ({' / '.join(names)})",
        "",
        f"| ordering | {' | '.join(tasks)} |",
        f"|---|{'---|' * len(tasks)}",
    ]
    for ordering in orderings:
        verdicts = [
            " / ".join(", ".join(e["verdict"] for e in keyed.get((ordering, task), [])) or "–" for keyed in by_key)
            for task in tasks
        ]
        lines.append(f"| {ordering} | {' | '.join(verdicts)} |")
    lines += ["", "## Differences", "", f"| ordering | task | {' | '.join(names)} |", f"|---|---|{'---|' * len(names)}"]
    for key in keys:
        cells = []
        for keyed in by_key:
            texts = []
            for entry in keyed.get(key, []):
                difference, seeds, record = _claim_figures(entry)
                variant = f" ({entry['variant']})" if len(keyed[key]) > 1 else ""
                texts.append(f"{difference}, {seeds} seeds, {record}: **{entry['verdict']}**{variant}")
            cells.append("<br>".join(texts) or "–")
        lines.append(f"| {key[0]} | {key[1]} | {' | '.join(cells)} |")
    return "\n".join(lines) + "\n"


def markdown(summary: dict[str, Any]) -> str:
    spec = summary["spec"]
    tasks = spec["tasks"]
    lines = [
        f"# Study `{summary['study']}`",
        "",
        f"Cells finished: {summary['cells_done']} of {summary['cells_total']}. Seeds {spec['seeds']}; every rule evaluated on "
        f"{spec['episodes']} episodes with env seeds {spec['eval_seed']}..{spec['eval_seed'] + spec['episodes'] - 1} "
        "(deterministic rules; "
        "the random rule with torch seeded alike). A cell's score is its mean episode return; the tables give mean ± std over "
        "seeds, "
        f"from {INTERVAL_MIN_SEEDS} seeds the 95% Student-t interval of the mean in brackets, and the IQM where its "
        "trimming removes seeds (4 seeds and more).",
        "",
        "Budgets: "
        + "; ".join(
            f"{m} {p['n_timesteps']:,} env steps" + (f" (also evaluated at {p['eval_at']})" if p["eval_at"] else "")
            for m, p in spec["methods"].items()
        )
        + ". SteerGenPO's stage 2 runs on its GenPO base: its total is both.",
        "",
        *(
            line
            for task, kwargs in spec.get("eval_env_kwargs", {}).items()
            for line in (
                f"{task} is evaluated as `gym.make({task!r}, {', '.join(f'{k}={v!r}' for k, v in kwargs.items())})`.",
                "",
            )
        ),
        "## Final return",
        "",
        "| method | " + " | ".join(tasks) + " |",
        "|---|" + "---|" * len(tasks),
    ]
    for label, per_task in summary["final_return"].items():
        lines.append(f"| {label} | " + " | ".join(_figure_text(per_task[t]) if t in per_task else "–" for t in tasks) + " |")
    lines += _per_seed_lines(summary["final_return"], tasks)
    if summary["latent_rules"]:
        entries = [entry for per_task in summary["latent_rules"].values() for entry in per_task.values()]
        with_std = any(entry.get("final_latent_std") is not None for entry in entries)
        lines += [
            "",
            "## Latent rules on each frozen GenPO",
            "",
            "random: z ~ N(0, sigma^2 I); zero: z = 0; steer: z = mu(s) of the stage-2 actor. steer − zero is paired "
            "(same base, same episodes); wins = seeds where steer > zero; episode std = a rule's spread over one seed's "
            "evaluation episodes, mean over seeds"
            + ("; final latent std = the actor's std at the end of stage 2, mean over seeds." if with_std else "."),
            "",
            "| stage 2 | task | random | zero | steer | steer − zero [95% interval] | wins | episode std (zero / steer) |"
            + (" final latent std |" if with_std else ""),
            "|---|---|---|---|---|---|---|---|" + ("---|" if with_std else ""),
        ]
        for label, per_task in summary["latent_rules"].items():
            for task in tasks:
                if task not in per_task:
                    continue
                entry = per_task[task]
                gain, d = entry["steer_minus_zero"], _decimals(entry["zero"]["mean"])
                interval = " [{:+.{d}f}, {:+.{d}f}]".format(*gain["mean_ci95"], d=d) if "mean_ci95" in gain else ""
                lines.append(
                    f"| {label} | {task} | {_figure_text(entry['random'])} | {_figure_text(entry['zero'])} | "
                    f"{_figure_text(entry['steer'])} "
                    f"| {_spread_text(gain, d, '+')}{interval} | {gain['wins']}/{gain['seeds']} | "
                    f"{gain['zero_episode_std']:.{d}f} / {gain['steer_episode_std']:.{d}f} |"
                    + (_std_cell(entry.get("final_latent_std")) if with_std else "")
                )
    lines += _validated_lines(summary, tasks)
    if summary["probability_of_improvement"]:
        lines += [
            "",
            "## Probability of improvement",
            "",
            "P(SteerGenPO > X) over every pair of a SteerGenPO seed and a seed of X (ties count "
            "one half): 1 means every SteerGenPO seed beat every seed of X.",
            "",
        ]
        for label, per_task in summary["probability_of_improvement"].items():
            others = sorted({other for values in per_task.values() for other in values})
            lines += [f"| {label} vs | " + " | ".join(tasks) + " |", "|---|" + "---|" * len(tasks)]
            for other in others:
                lines.append(
                    f"| {other} | "
                    + " | ".join(f"{per_task[t][other]:.2f}" if other in per_task.get(t, {}) else "–" for t in tasks)
                    + " |"
                )
            lines.append("")
    lines += _claim_lines(summary["claims"])
    lines += _aggregate_lines(summary.get("across_tasks", {}))
    if summary["time_to_ppo_return"]:
        lines += [
            "",
            "## Wall time to the project PPO's final training return",
            "",
            "Seconds (one torch thread) until a seed's training curve first reaches the final training return of the "
            "project's PPO run (mean of its seeds' last curve points), mean over the seeds that reach it, with how many "
            "do; – where none does within its budget. SteerGenPO's clock includes its GenPO base's training. Cells ran "
            "beside other one-core runs, so their clocks carry that machine's load.",
            "",
            "| method | " + " | ".join(tasks) + " |",
            "|---|" + "---|" * len(tasks),
        ]
        labels = sorted({label for entry in summary["time_to_ppo_return"].values() for label in entry["wall_s"]})
        for label in labels:
            cells = []
            for task in tasks:
                entry = summary["time_to_ppo_return"].get(task, {}).get("wall_s", {}).get(label)
                if entry is None:
                    cells.append("–")
                else:
                    mean = "–" if entry["mean"] is None else f"{entry['mean']:.0f}"
                    cells.append(f"{mean} ({entry['reached']}/{entry['seeds']} seeds)")
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Training wall time per cell (s, mean over seeds; one torch thread per cell)",
        "",
        "| method | " + " | ".join(tasks) + " |",
        "|---|" + "---|" * len(tasks),
    ]
    for method, per_task in summary["wall_s_mean"].items():
        lines.append(f"| {method} | " + " | ".join(f"{per_task[t]:.0f}" if t in per_task else "–" for t in tasks) + " |")
    lines += _cpu_model_lines(summary.get("cpu_models", {}))
    lines += [
        "",
        "Figures: `learning_curves.png` (training episode returns, mean and min–max over seeds, against env steps and wall "
        "time)",
    ]
    if summary["latent_rules"]:
        lines[-1] += ", `latent_rules.png` (rules per stage-2 variant, mean and each seed)"
    lines[-1] += "."
    return "\n".join(lines) + "\n"


def _curve_groups(cells: list[dict[str, Any]]) -> dict[str, dict[str, list[dict[str, Any]]]]:
    groups: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for cell in cells:
        if cell["curve"]["env_steps"]:
            label = method_label(
                cell,
                {"ppo": "deterministic", "ppo_zoo": "deterministic", "genpo": "zero", "steergenpo": "steer"}[cell["method"]],
            )
            groups[cell["task"]][label.replace("GenPO-zero", "GenPO")].append(cell["curve"])
    return groups


def plot_learning_curves(cells: list[dict[str, Any]], tasks: list[str], path: Path) -> Path:
    matplotlib = require("matplotlib", "report", "sgpo study --report")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = _curve_groups(cells)
    labels = sorted({label for per_task in groups.values() for label in per_task})
    colours = {label: f"C{index % 10}" for index, label in enumerate(labels)}  # one colour per method in every panel
    legend_rows = sum(len(textwrap.wrap(label, 90)) for label in labels)
    legend_in = 0.3 + 0.17 * legend_rows
    figure, axes = plt.subplots(2, len(tasks), figsize=(4.2 * len(tasks), 6.2 + legend_in), squeeze=False)
    for column, task in enumerate(tasks):
        for label, curves in groups.get(task, {}).items():
            for row, x_key in enumerate(("env_steps", "wall_s")):
                grid, mean, low, high = _curve_band(curves, x_key)
                axes[row, column].plot(grid, mean, color=colours[label])
                axes[row, column].fill_between(grid, low, high, color=colours[label], alpha=0.2)
        if not groups.get(task):
            for axis in axes[:, column]:
                axis.text(0.5, 0.5, "no cells yet", ha="center", va="center", transform=axis.transAxes)
        axes[0, column].set_title(task)
        axes[0, column].set_xlabel("env steps")
        axes[1, column].set_xlabel("wall time (s, one thread)")
        for row in range(2):
            axes[row, column].set_ylabel("training episode return")
            axes[row, column].grid(alpha=0.3)
    seeds = {label: [len(groups.get(task, {}).get(label, [])) or "–" for task in tasks] for label in labels}
    texts = [textwrap.fill(f"{label}: seeds per column {', '.join(map(str, seeds[label]))}", 90) for label in labels]
    handles = [plt.Line2D([], [], color=colours[label], linewidth=3) for label in labels]
    figure.legend(handles, texts, loc="lower center", ncol=1, fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, legend_in / (6.2 + legend_in), 1, 1))
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


def plot_latent_rules(summary: dict[str, Any], cells: list[dict[str, Any]], path: Path) -> Path:
    matplotlib = require("matplotlib", "report", "sgpo study --report")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = [t for t in summary["spec"]["tasks"] if any(t in per_task for per_task in summary["latent_rules"].values())]
    variants = list(summary["latent_rules"])
    figure, axes = plt.subplots(1, len(tasks), figsize=(max(4.5, 1.6 * len(variants) + 1.5) * len(tasks), 4.2), squeeze=False)
    width = 0.8 / len(LATENT_RULES)
    for column, task in enumerate(tasks):
        axis = axes[0, column]
        for index, rule in enumerate(LATENT_RULES):
            means = [
                summary["latent_rules"][v][task][rule]["mean"] if task in summary["latent_rules"][v] else np.nan
                for v in variants
            ]
            positions = np.arange(len(variants)) + (index - 1) * width
            axis.bar(positions, means, width, label=rule)
            for position, variant in zip(positions, variants):
                seeds = [
                    c["eval"][rule]["mean"]
                    for c in cells
                    if c["method"] == "steergenpo" and c["task"] == task and method_label(c, "steer") == variant
                ]
                axis.scatter([position] * len(seeds), seeds, color="black", s=8, zorder=3)
        axis.set_xticks(np.arange(len(variants)))
        axis.set_xticklabels(
            [v.replace("SteerGenPO ", "").replace(" ", "\n", 1).replace(", ", "\n") for v in variants], fontsize=7
        )
        axis.set_title(f"{task}: bars mean over seeds, dots seeds", fontsize=10)
        axis.set_ylabel("evaluation return")
        axis.legend(fontsize=7)
        axis.grid(alpha=0.3, axis="y")
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


def _finished_cells(study_path: Path, results_folder: Path | None) -> tuple[Study, Path, list[dict[str, Any]]]:
    """The study, its results folder (default ``docs/results/<study>``) and its finished cells; refuses a folder that
    holds another study's results or none yet."""
    study = load_study(study_path)
    results_folder = Path(results_folder or Path("docs") / "results" / study.name)
    marker = results_folder / "study.json"
    if not marker.is_file() or json.loads(marker.read_text()).get("fingerprint") != study.fingerprint():
        raise ValueError(f"{results_folder} holds no results of {study_path} (run `sgpo study {study_path}` first)")
    cells = load_cells(study, results_folder)
    if not cells:
        raise ValueError(f"{results_folder}: no finished cells to report yet")
    return study, results_folder, cells


def write_report(study_path: Path, results_folder: Path | None = None, beside: list[Path] | None = None) -> list[Path]:
    """summary.json, summary.md and the PNG figures in the study's results folder; returns their paths.

    ``beside``: other study files (their results in ``docs/results/<study>``) whose cells judge the same orderings,
    written beside this study's in ``claims.md``.
    """
    for module in REPORT_MODULES:  # the report extra, named before any file is read
        require(module, "report", "sgpo study --report")
    study, results_folder, cells = _finished_cells(study_path, results_folder)
    others = [_finished_cells(path, None) for path in beside or []]
    summary = summarize(study, cells)
    written = [results_folder / "summary.json", results_folder / "summary.md"]
    written[0].write_text(json.dumps(summary, indent=1) + "\n")
    written[1].write_text(markdown(summary))
    written.append(plot_learning_curves(cells, study.spec["tasks"], results_folder / "learning_curves.png"))
    if summary["latent_rules"]:
        written.append(plot_latent_rules(summary, cells, results_folder / "latent_rules.png"))
    if others:
        judged = [(study.name, summary["claims"])] + [(other.name, claims(other_cells)) for other, _, other_cells in others]
        written.append(results_folder / "claims.md")
        written[-1].write_text(claims_side_by_side(judged))
    return written
