"""Markdown reports of the reproduction: measured cells beside the paper's, and its claims."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from itertools import pairwise
from pathlib import Path

from rfrl.reproduce.experiments import (
    BLOCK_CHOICES,
    BLOCK_MAX_STEPS,
    CHOICES,
    GRID_N,
    GRID_STEPS,
    MAZES,
    TABLE7_N,
    TABLE7_STEPS,
    Cell,
    Experiment,
)
from rfrl.reproduce.figures import grid_figure, learning_curves, table7_figure
from rfrl.reproduce.paper import PAPER, PAPER_TABLE7
from rfrl.reproduce.runner import CellResult
from rfrl.stats import summarize

__all__ = ["RECIPE_TITLES", "pick_and_place_seconds", "write_index", "write_report"]

Results = Mapping[Cell, CellResult]
_NAMES = {"resets": "resets", "failures": "failures", "episodes": "episodes", "total_steps": "total steps"}


def _mean(result: CellResult, metric: str) -> float:
    return summarize([float(r[metric]) for r in result.records]).mean


def _summary_text(result: CellResult, metric: str) -> str:
    s = summarize([float(r[metric]) for r in result.records])
    return f"{s.mean:.1f} ± {s.std:.1f} [{s.low:.1f}, {s.high:.1f}]"


def _cell_text(result: CellResult, metric: str, paper: float | None) -> str:
    return _summary_text(result, metric) + (f" ({paper:g})" if paper is not None else " (–)")


def _paper(experiment: Experiment, cell: Cell) -> dict[str, float]:
    """The paper's numbers for a cell (block stacking has one paper table, whatever the env)."""
    env = "blocks" if experiment.family == "blocks" else cell.env
    return PAPER.get((experiment.paper_table, env, cell.label), {})


def _env_column(experiment: Experiment) -> str:
    return "maze" if experiment.family == "maze" else "env"


def _by(results: Results, env: str, label: str) -> CellResult:
    for cell, result in results.items():
        if cell.env == env and cell.label == label:
            return result
    raise KeyError((env, label))


def _table(experiment: Experiment, results: Results, metrics: tuple[str, ...]) -> list[str]:
    lines = [
        f"| {_env_column(experiment)} | method | " + " | ".join(_NAMES[m] for m in metrics) + " | converged |",
        "|---|---|" + "---|" * len(metrics) + "---|",
    ]
    for cell, result in results.items():
        paper = _paper(experiment, cell)
        cells = [_cell_text(result, m, paper.get(m)) for m in metrics]
        conv = sum(bool(r["converged"]) for r in result.records)
        lines.append(f"| {cell.env} | {cell.label} | " + " | ".join(cells) + f" | {conv}/{len(result.records)} |")
    return lines


def _disagreements(experiment: Experiment, results: Results, metrics: tuple[str, ...]) -> list[str]:
    """Cells whose mean is far from the paper's (more than 25% and more than 1 apart)."""
    out = []
    for cell, result in results.items():
        paper = _paper(experiment, cell)
        for metric in metrics:
            if metric not in paper:
                continue
            mean, ref = _mean(result, metric), paper[metric]
            if abs(mean - ref) > max(1.0, 0.25 * abs(ref)):
                out.append(f"- {cell.env} {cell.label} {_NAMES[metric]}: measured {mean:.1f}, paper {ref:g}")
    if any(("episodes" in line or "total steps" in line) for line in out):
        out.append(
            "- Episodes and total steps *to converge* depend on the convergence criterion, which "
            "the paper does not define; rfrl's (below) declares convergence as soon as the greedy "
            "policy is optimal for 5 episodes in a row, which comes far earlier than the paper's "
            "counts suggest. The fixed-budget table is the criterion-free comparison."
        )
    if experiment.family == "blocks" and any("total steps" in line for line in out):
        out.append(
            "- The paper's block-stacking step counts cannot count placements: an episode of "
            "standard Q-learning ends at the goal or at the first fall, so it holds at most 4 "
            "placements, yet the paper reports 3824 steps in 157 episodes (24 an episode)."
        )
    return out


def _tie_note(results: Results) -> list[str]:
    """Block stacking: a warning when every run 'converged' at its first episode, which is what
    a greedy check that breaks ties toward the lowest action measures on this task."""
    if not all(r["episodes_to_converge"] == 1 for res in results.values() for r in res.records):
        return []
    return [(
        "- Every run 'converged' at episode 1: the greedy check breaks ties toward the lowest "
        "action, and the blocks A, B, C, D are actions 0-3, so an untrained Q-table (all ties) "
        "already stacks A-B-C-D. The counts *to converge* are then the first episode's and say "
        "nothing about learning; the fixed-budget counts are the measurement here "
        "(docs/semantics.md, block stacking: strict ties)."
    )]


def _budget_table(experiment: Experiment, results: Results) -> list[str]:
    lines = [f"| {_env_column(experiment)} | method | episodes | resets | failures | total steps |",
             "|---|---|---|---|---|---|"]
    for cell, result in results.items():
        vals = [_summary_text(result, f"budget_{m}") for m in ("resets", "failures", "total_steps")]
        lines.append(f"| {cell.env} | {cell.label} | {cell.episodes} | " + " | ".join(vals) + " |")
    return lines


def _claim(text: str, holds: bool, detail: str) -> str:
    return f"- {'holds' if holds else '**does not hold**'}: {text} ({detail})"


def _fewer(text: str, a: CellResult, b: CellResult, metric: str, *, factor: float = 1.0) -> str:
    """The claim that ``a``'s mean ``metric`` is below ``factor`` times ``b``'s."""
    x, y = _mean(a, metric), _mean(b, metric)
    return _claim(text, x < factor * y, f"{x:.1f} vs {y:.1f}")


def _fewest(text: str, best: CellResult, others: tuple[CellResult, ...], metric: str = "resets") -> str:
    """The claim that ``best`` has the smallest mean ``metric`` of all (ties count)."""
    x = _mean(best, metric)
    return _claim(text, x <= min(_mean(o, metric) for o in others), f"{x:.2f}")


# -- claims of each part --------------------------------------------------------------------
def _claims_table1(r: Results) -> list[str]:
    m = {c.label: res for c, res in r.items()}
    lnt = m["reset-policy"]
    out = [
        _claim("MSR and RFRL need no resets on maze-4x4", _mean(m["msr"], "resets") == 0 == _mean(m["rfrl"], "resets"),
               f"msr {_mean(m['msr'], 'resets'):.2f}, rfrl {_mean(m['rfrl'], 'resets'):.2f}"),
    ]
    for k in ("fp", "msr", "rfrl"):
        for metric in ("resets", "total_steps"):
            out.append(_fewer(f"{k} needs fewer {_NAMES[metric]} than the reset policy", m[k], lnt, metric))
    return out


def _claims_table2(r: Results) -> list[str]:
    out = []
    for env in MAZES:
        std, fp, msr, rf = (_by(r, env, k) for k in ("standard", "fp", "msr", "rfrl"))
        for k, res in (("FP", fp), ("MSR", msr)):
            out.append(_fewer(f"{k} needs fewer resets than standard Q-learning on {env}", res, std, "resets"))
            for metric in ("episodes", "total_steps"):
                out.append(_fewer(f"{k} converges in fewer {_NAMES[metric]} than standard on {env}", res, std, metric))
        limit = 0.0 if env == "maze-4x4" else 1.0
        out.append(_claim(f"MSR needs {'no' if limit == 0 else 'almost no (< 1)'} resets on {env}",
                          _mean(msr, "resets") <= limit if limit == 0 else _mean(msr, "resets") < limit,
                          f"{_mean(msr, 'resets'):.2f}"))
        out.append(_fewest(f"RFRL needs the fewest resets of the four on {env}", rf, (std, fp, msr)))
        out.append(_fewer(f"MSR converges in fewer episodes than FP on {env}", msr, fp, "episodes"))
    return out


def _claims_table3(r: Results) -> list[str]:
    out = []
    for env in MAZES:
        std, fp, msr = (_by(r, env, k) for k in ("standard", "fp", "msr"))
        out.append(_fewer(f"MSR fails less than standard Q-learning on {env}", msr, std, "failures"))
        out.append(_fewer(f"FP fails far less than MSR on {env}", fp, msr, "failures", factor=0.5))
        same = all(a["failures"] == a["resets"] for x in (std, fp) for a in x.records)
        out.append(_claim(f"failures equal resets for standard and FP on {env} (every failure is a reset)", same,
                          "checked run by run"))
    return out


def _claims_table5(r: Results) -> list[str]:
    out = []
    for env in MAZES:
        std, fp, msr, rf = (_by(r, env, k) for k in ("standard", "fp", "msr", "rfrl"))
        out.append(_claim(f"RFRL's resets stay close to zero (< 1) under slips on {env}",
                          _mean(rf, "resets") < 1.0, f"{_mean(rf, 'resets'):.2f}"))
        out.append(_fewest(f"RFRL needs the fewest resets of the four under slips on {env}", rf, (std, fp, msr)))
        out.append(_claim(f"RFRL and MSR need fewer resets than standard Q-learning under slips on {env}",
                          max(_mean(rf, "resets"), _mean(msr, "resets")) < _mean(std, "resets"),
                          f"rfrl {_mean(rf, 'resets'):.1f}, msr {_mean(msr, 'resets'):.1f}, standard {_mean(std, 'resets'):.1f}"))
    return out


def _grid_means(r: Results, env: str) -> dict[tuple[int, int], float]:
    return {(c.spec.history_length, c.spec.max_steps): _mean(res, "resets") for c, res in r.items() if c.env == env}


def _claims_fig6(r: Results) -> list[str]:
    g4, g11 = _grid_means(r, "maze-4x4"), _grid_means(r, "maze-11x11")
    best = lambda g, steps: min(GRID_N, key=lambda n: (g[(n, steps)], n))
    return [
        _claim("on maze-4x4 MSR needs no resets for every N and step limit", max(g4.values()) == 0,
               f"largest mean {max(g4.values()):.2f}"),
        _claim("on maze-11x11 with 400 steps an episode, N = 1 gives the fewest resets", best(g11, 400) == 1,
               f"best N {best(g11, 400)}, resets by N " + ", ".join(f"{g11[(n, 400)]:.1f}" for n in GRID_N)),
        _claim("on maze-11x11 with 800 steps an episode, N = 2 or 3 beats N = 1 (larger N helps when steps are plentiful)",
               min(g11[(2, 800)], g11[(3, 800)]) < g11[(1, 800)],
               f"N=1 {g11[(1, 800)]:.1f}, N=2 {g11[(2, 800)]:.1f}, N=3 {g11[(3, 800)]:.1f}"),
    ]


def _claims_fig7(r: Results) -> list[str]:
    g11 = _grid_means(r, "maze-11x11")
    out = []
    for n in (1, 3, 7):
        ys = [g11[(n, s)] for s in GRID_STEPS]
        out.append(_claim(f"on maze-11x11 resets fall as the step limit grows (N = {n}: 100 vs 1000 steps)",
                          ys[-1] < ys[0], f"{ys[0]:.1f} -> {ys[-1]:.1f}"))
    big = GRID_STEPS[-1]
    out.append(_claim("on maze-11x11 with 1000 steps, a larger N (3) needs fewer resets than N = 1",
                      g11[(3, big)] < g11[(1, big)], f"N=1 {g11[(1, big)]:.2f}, N=3 {g11[(3, big)]:.2f}"))
    return out


def _claims_table6(r: Results) -> list[str]:
    m = {c.label: res for c, res in r.items()}
    std, fp, msr, rf = (m[k] for k in ("standard", "fp", "msr", "rfrl"))
    def zero(res: CellResult, key: str) -> bool:
        return max(x[key] for x in res.records) == 0

    out = [
        _fewest("RFRL needs the fewest resets of the four", rf, (std, fp, msr)),
        _fewest("RFRL converges in the fewest episodes of the four", rf, (std, fp, msr), "episodes"),
        _fewest("RFRL converges in the fewest total steps of the four", rf, (std, fp, msr), "total_steps"),
        _claim("the number of resets is zero if MSR is used (MSR and RFRL, every run, up to "
               "convergence and over the whole budget)",
               all(zero(x, k) for x in (msr, rf) for k in ("resets", "budget_resets")),
               f"largest: msr {max(x['budget_resets'] for x in msr.records)}, rfrl {max(x['budget_resets'] for x in rf.records)}"),
        _fewer("FP needs fewer resets than standard Q-learning", fp, std, "resets"),
        _fewer("FP needs fewer resets than standard Q-learning over the budget", fp, std, "budget_resets"),
        _claim("FP still needs resets (the paper: 11.6 on average)", _mean(fp, "budget_resets") > 0,
               f"{_mean(fp, 'budget_resets'):.1f} over the budget"),
    ]
    for k, res in (("FP", fp), ("MSR", msr)):
        for metric in ("episodes", "total_steps"):
            out.append(_fewer(f"{k} converges in fewer {_NAMES[metric]} than standard Q-learning", res, std, metric))
    fails = {k: _mean(x, "budget_failures") for k, x in (("fp", fp), ("rfrl", rf), ("msr", msr))}
    out.append(_claim("FP and RFRL fail less than MSR over the budget (masking recorded falls)",
                      max(fails["fp"], fails["rfrl"]) < fails["msr"],
                      f"fp {fails['fp']:.1f}, rfrl {fails['rfrl']:.1f}, msr {fails['msr']:.1f}"))
    same = all(a["failures"] == a["resets"] for x in (std, fp) for a in x.records)
    out.append(_claim("failures equal resets for standard and FP (every fall is a reset)", same, "checked run by run"))
    return out


def _table7_means(r: Results, method: str) -> dict[tuple[int, int], CellResult]:
    return {(c.spec.history_length, c.spec.max_steps): res for c, res in r.items() if c.label == method}


def _claims_table7(r: Results) -> list[str]:
    g = _table7_means(r, "msr")

    def res(n: int, max_steps: int, key: str = "resets") -> float:
        return _mean(g[(n, max_steps)], key)

    def fmt(ys: list[float]) -> str:
        return ", ".join(f"{y:.1f}" for y in ys)

    steps = BLOCK_MAX_STEPS
    out = []
    for key, when in (("resets", "to converge"), ("budget_resets", "over the budget")):
        by_n = [res(n, steps, key) for n in TABLE7_N]
        by_steps = [res(3, s, key) for s in TABLE7_STEPS]
        out += [
            _claim(f"MSR's resets {when} fall as N grows from 0 to 3 ({steps} steps an episode)",
                   all(a > b for a, b in pairwise(by_n[:4])), f"N = 0..4: {fmt(by_n)}"),
            _claim(f"N = 3 and N = 4 recover every failure: no resets {when}", by_n[3] == 0 == by_n[4],
                   f"{by_n[3]:.2f}, {by_n[4]:.2f}"),
            _claim(f"at N = 3, resets {when} fall as the step limit grows from 10 to 50",
                   by_steps[0] >= by_steps[1] >= by_steps[2] and by_steps[0] > by_steps[2],
                   f"10, 20, 50, 100 steps: {fmt(by_steps)}"),
            _claim(f"at N = 3, 50 and 100 steps an episode need no resets {when}", by_steps[2] == 0 == by_steps[3],
                   f"{by_steps[2]:.2f}, {by_steps[3]:.2f}"),
        ]
    time_n = [res(n, steps, "total_steps") for n in TABLE7_N]
    out += [
        _claim("N = 0 (no recovery) needs as many resets as it has failures (standard Q-learning)",
               all(x["budget_resets"] == x["budget_failures"] for x in g[(0, steps)].records), "checked run by run"),
        _claim("N = 4 takes longer to train than N = 3 (unnecessary recovery; robot time ∝ total steps to converge)",
               time_n[4] > time_n[3], f"total steps {time_n[3]:.1f} vs {time_n[4]:.1f}"),
        _claim("training is shortest at N = 3 of N = 0..4 (robot time; the manual resets' human time is not in it)",
               time_n[3] <= min(time_n), "total steps to converge " + fmt(time_n)),
        _claim("more steps an episode do not lengthen training (100 vs 50 steps, N = 3)",
               res(3, 100, "total_steps") <= res(3, 50, "total_steps"),
               f"total steps to converge {res(3, 50, 'total_steps'):.1f} vs {res(3, 100, 'total_steps'):.1f}"),
    ]
    return out


_CLAIMS: dict[str, Callable[[Results], list[str]]] = {
    "table1": _claims_table1, "table2": _claims_table2, "table3": _claims_table3, "table5": _claims_table5,
    "fig6": _claims_fig6, "fig7": _claims_fig7, "table6": _claims_table6, "table7": _claims_table7,
}


def _figures(experiment: Experiment, results: Results, out: Path) -> list[Path]:
    paths = []
    if experiment.paper_table == "table6":
        curves = {c.label: res.curves for c, res in results.items()}
        env = next(iter(results)).env
        paths.append(learning_curves(curves, out / f"{experiment.name}-{env}-curves.png",
                                     title=f"{env}: cumulative resets and failures"))
    if experiment.paper_table == "table7":
        methods = dict.fromkeys(c.label for c in results)
        means = {
            m: {key: (_mean(res, "resets"), _mean(res, "budget_resets")) for key, res in _table7_means(results, m).items()}
            for m in methods
        }
        paths.append(table7_figure(
            means, {k: v["resets"] for k, v in PAPER_TABLE7.items()}, out / f"{experiment.name}-resets.png",
            n_values=TABLE7_N, step_values=TABLE7_STEPS, steps_at=BLOCK_MAX_STEPS, n_at=3,
            title=f"{next(iter(results)).env}: manual resets against N and the step limit",
        ))
    if experiment.name in ("table2", "table5"):
        for env in MAZES:
            curves = {c.label: res.curves for c, res in results.items() if c.env == env}
            tag = "slip" if experiment.name == "table5" else "deterministic"
            paths.append(learning_curves(curves, out / f"{experiment.name}-{env}-curves.png",
                                         title=f"{env}, {tag}: cumulative resets and failures"))
    if experiment.name in ("fig6", "fig7"):
        for env in MAZES:
            means = _grid_means(results, env)
            x_is_n = experiment.name == "fig6"
            paths.append(grid_figure(
                means, out / f"{experiment.name}-{env}.png",
                x_values=GRID_N if x_is_n else GRID_STEPS, line_values=GRID_STEPS if x_is_n else GRID_N,
                x_is_n=x_is_n, title=f"{env}: {'resets against N' if x_is_n else 'resets against the step limit'}",
            ))
    return paths


def _grid_table(results: Results, env: str) -> list[str]:
    g = _grid_means(results, env)
    lines = ["| N \\ steps | " + " | ".join(str(s) for s in GRID_STEPS) + " |", "|---|" + "---|" * len(GRID_STEPS)]
    for n in GRID_N:
        lines.append(f"| {n} | " + " | ".join(f"{g[(n, s)]:.2f}" for s in GRID_STEPS) + " |")
    return lines


def pick_and_place_seconds() -> float | None:
    """Simulated seconds of one full pick-and-place of the JACO arm, or ``None`` when
    :mod:`rfrl.envs.jaco.timing` is not available (imported lazily: it is only needed here)."""
    try:
        from rfrl.envs.jaco.timing import PICK_AND_PLACE_SECONDS
    except ImportError:
        return None
    return float(PICK_AND_PLACE_SECONDS)


def _hours(steps: float, seconds: float | None) -> str:
    if seconds is None:
        return "–"
    hours = steps * seconds / 3600
    return f"{hours:.2f} h" if hours >= 1 else f"{hours:.3f} h"


def _table7_lines(results: Results, wall_seconds: float | None) -> list[str]:
    seconds = pick_and_place_seconds()
    lines = [
        "Robot time = total steps × " + (
            f"{seconds:.2f} s, the simulated duration of one full pick-and-place of the JACO arm "
            "(`rfrl.envs.jaco.timing.PICK_AND_PLACE_SECONDS`)." if seconds is not None else
            "the simulated duration of one pick-and-place of the JACO arm, which needs "
            "`rfrl.envs.jaco.timing.PICK_AND_PLACE_SECONDS` (not available here: shown as –)."
        ), "",
    ]
    if wall_seconds is not None:
        steps = sum(r["budget_total_steps"] for res in results.values() for r in res.records)
        runs = sum(len(res.records) for res in results.values())
        lines += [(f"Wall time: computing this table's missing runs took {wall_seconds:.1f} s here (batched, "
                   f"symbolic env); the arm would need {_hours(steps, seconds)} of robot time for all {runs} runs "
                   f"({steps} steps over their budgets)."), ""]
    rows = [("N", n, (n, BLOCK_MAX_STEPS)) for n in TABLE7_N] + [("steps", s, (3, s)) for s in TABLE7_STEPS]
    for method in dict.fromkeys(c.label for c in results):
        g = _table7_means(results, method)
        paper = method == "msr"
        lines += [f"### {method.upper()}" + (" (the paper's Table 7)" if paper else " (no paper values)"), ""]
        lines += [
            ("| parameter | value | resets to converge | resets over the budget | paper resets | total steps to "
             "converge | robot time to converge | robot time over the budget | paper time | converged |"),
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for kind, value, key in rows:
            res = g[key]
            ref = PAPER_TABLE7.get(key, {}) if paper else {}
            label = f"N (max steps {BLOCK_MAX_STEPS})" if kind == "N" else "max steps (N = 3)"
            conv = sum(bool(r["converged"]) for r in res.records)
            lines.append(
                f"| {label} | {value} | {_summary_text(res, 'resets')} | {_summary_text(res, 'budget_resets')} | "
                f"{ref.get('resets', '–')} | {_summary_text(res, 'total_steps')} | "
                f"{_hours(_mean(res, 'total_steps'), seconds)} | {_hours(_mean(res, 'budget_total_steps'), seconds)} | "
                f"{str(ref['training_hours']) + ' h' if 'training_hours' in ref else '–'} | {conv}/{len(res.records)} |"
            )
        lines.append("")
    return lines


def write_report(experiment: Experiment, results: Results, out: Path, *, wall_seconds: float | None = None) -> Path:
    """Writes ``out/<name>.md`` (and its figures) for one table or figure of the paper."""
    out.mkdir(parents=True, exist_ok=True)
    runs = len(next(iter(results.values())).records)
    lines = [f"# {experiment.title}", ""]
    lines += ["Measured by `rfrl reproduce " + experiment.name + "`; cells are mean ± std [95% CI] over "
              f"{runs} runs, the paper's value " + ("beside it." if experiment.paper_table == "table7" else "in parentheses."), ""]
    if experiment.metrics:
        lines += _table(experiment, results, experiment.metrics) + [""]
        lines += ["Counts at the fixed budget (every run plays it whole):", ""]
        lines += _budget_table(experiment, results) + [""]
        far = _disagreements(experiment, results, experiment.metrics)
        if experiment.family == "blocks":
            far += _tie_note(results)
        if far:
            lines += ["## Where the measurement disagrees with the paper's numbers", ""] + far + [""]
    elif experiment.paper_table == "table7":
        lines += _table7_lines(results, wall_seconds)
        note = _tie_note(results)
        if note:
            lines += ["## Where the measurement cannot be compared", ""] + note + [""]
    else:
        for env in MAZES:
            lines += [f"Mean manual resets of MSR on {env} (rows N, columns the step limit):", ""]
            lines += _grid_table(results, env) + [""]
    figures = _figures(experiment, results, out)
    for path in figures:
        lines += [f"![{path.stem}]({path.name})", ""]
    lines += ["## The paper's claims, checked against this measurement", ""] + _CLAIMS[experiment.paper_table](results) + [""]
    choices = BLOCK_CHOICES if experiment.family == "blocks" else CHOICES
    lines += ["## Choices where the paper is silent", ""] + [f"- {k}: {v}" for k, v in choices.items()]
    if wall_seconds is not None:
        lines += ["", f"Computed in {wall_seconds:.1f} s on this machine (runs already in the store are not recomputed)."]
    path = out / f"{experiment.name}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


#: Index titles of the reports that are not :data:`~rfrl.reproduce.experiments.EXPERIMENTS`
#: (Table 4 has its own runner; the DQN tables are written by recipes).
RECIPE_TITLES: dict[str, str] = {
    "table4": "Table 4: failure prediction from prior knowledge (relation network, fp and rfrl)",
    "dqn": "DQN with the four methods (maze-11x11, blocks, jaco-blocks; recipes/dqn_maze.py, recipes/dqn_blocks.py)",
}


def write_index(out: Path, reports: Mapping[str, Path], titles: Mapping[str, str]) -> Path:
    """``out/README.md`` linking every report present in ``out``, each with its pictures: a
    picture belongs to the longest report name its file name starts with (``table6-jaco-...``
    is Table 6 on JACO's, not Table 6's)."""
    regenerate = ("Regenerate with `rfrl reproduce maze-all`, `rfrl reproduce table6` and "
                  "`rfrl reproduce table7` (runs are cached in the results store).")
    lines = ["# Reproduced results", "", regenerate, ""]
    present = {p.stem: p for p in sorted(out.glob("*.md")) if p.name != "README.md"}
    present.update({k: v for k, v in reports.items()})
    pictures: dict[str, list[Path]] = {name: [] for name in present}
    for png in sorted(out.glob("*.png")):
        owners = [n for n in present if png.stem.startswith((f"{n}-", f"{n}_"))]
        if owners:
            pictures[max(owners, key=len)].append(png)
    for name, path in sorted(present.items()):
        lines.append(f"- [{titles.get(name) or RECIPE_TITLES.get(name, name)}]({path.name})")
        lines += [f"  - [{png.stem}]({png.name})" for png in pictures[name]]
    index = out / "README.md"
    index.write_text("\n".join(lines) + "\n")
    return index

