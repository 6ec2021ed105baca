"""Plain-text rendering of the experiments' tables (no pandas), our figures beside the paper's."""

from . import _paper

__all__ = ["format_table", "table_i_text", "table_ii_text", "generalisation_text"]


def format_table(header, rows, *, title=None):
    """Render rows of strings as an aligned, monospaced table.

    Parameters
    ----------
    header : list of list of str
        One or more header lines, each with one cell per column.
    rows : list of list of str
        Body rows, one cell per column.
    title : str, default=None
        A line printed above the table.

    Returns
    -------
    text : str

    Examples
    --------
    >>> from sklearn_tpgmr.experiments import format_table
    >>> print(format_table([["method", "error"]], [["TP-GMR", "0.28"], ["αTP-GMR", "0.21"]]))
    method   error
    -------  -----
    TP-GMR   0.28
    αTP-GMR  0.21
    """
    lines = list(header) + list(rows)
    n_cols = max(len(line) for line in lines)
    lines = [list(line) + [""] * (n_cols - len(line)) for line in lines]
    widths = [max(len(line[c]) for line in lines) for c in range(n_cols)]

    def render(line):
        return "  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip()

    out = [title] if title else []
    out += [render(line) for line in lines[: len(header)]]
    out.append("  ".join("-" * w for w in widths))
    out += [render(line) for line in lines[len(header) :]]
    return "\n".join(out)


def _pm(mean_std, digits):
    mean, std = mean_std
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def table_i_text(tables, *, paper=_paper.TABLE_I):
    """Table I: leave-one-out errors per setting, the paper's figure beside its own metric.

    Parameters
    ----------
    tables : dict of str to dict
        Setting name to the output of :func:`~sklearn_tpgmr.experiments.leave_one_out`.
    paper : dict, default=the paper's Table I
        Method name to (mean, std).

    Returns
    -------
    text : str

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import leave_one_out, table_i_text
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> table = leave_one_out(data.X, data.frames, {"TP-GMR": TPGMR()})
    >>> lines = table_i_text({"pbdlib": table}).splitlines()
    >>> lines[0][:46]
    'Table I: exhaustive leave-one-out error over 3'
    >>> lines[-1].split()[:4]  # the method, then the paper's figure
    ['TP-GMR', '0.279', '±', '0.146']
    >>> len(lines)  # title, two header lines, the rule, one row per method
    5
    """
    settings = list(tables)
    methods = list(next(iter(tables.values())))
    n_folds = len(next(iter(next(iter(tables.values())).values()))["rmse"])
    header = [
        ["", "paper"] + ["mean Euclidean error"] + [""] * (len(settings) - 1) + ["RMSE"],
        ["method", "(Data02)"] + [f"ours, {s}" for s in settings] * 2,
    ]
    rows = []
    for m in methods:
        row = [m, _pm(paper[m], 3) if m in paper else "-"]
        for key in ("mean_euclidean_error", "rmse"):
            for s in settings:
                t = tables[s][m]
                row.append(_pm((t[f"{key}_mean"], t[f"{key}_std"]), 3))
        rows.append(row)
    title = (
        f"Table I: exhaustive leave-one-out error over {n_folds} folds, mean ± std (ddof=1). "
        "The paper's 'RMSE' is the mean Euclidean error."
    )
    return format_table(header, rows, title=title)


_TABLE_II_KEYS = (
    ("constraint_error", "constraint error", 2),
    ("end_point_error", "end-point error", 3),
    ("path_length", "path length", 2),
)


def table_ii_text(grid, *, paper=_paper.TABLE_II):
    """Table II: grid means ± std of the three criteria, each beside the paper's.

    Parameters
    ----------
    grid : dict
        Output of :func:`~sklearn_tpgmr.experiments.extrapolation_grid`.
    paper : dict, default=the paper's Table II
        Method name to criterion name to (mean, std).

    Returns
    -------
    text : str

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import extrapolation_grid, table_ii_text
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> grid = extrapolation_grid(data.X, data.frames, {"TP-GMR": TPGMR()}, n_points=3)
    >>> lines = table_ii_text(grid).splitlines()
    >>> print(lines[0][:48])
    Table II: extrapolation grid, 3 × 3 start frames
    >>> lines[2].split()
    ['method', 'ours', 'paper', 'ours', 'paper', 'ours', 'paper']
    >>> "19.34 ± 2.59" in lines[-1]  # the paper's constraint error of TP-GMR
    True
    """
    header = [[""], ["method"]]
    for _, label, _ in _TABLE_II_KEYS:
        header[0] += [label, ""]
        header[1] += ["ours", "paper"]
    rows = []
    for m, row in grid["methods"].items():
        cells = [m]
        for key, _, digits in _TABLE_II_KEYS:
            cells.append(_pm((row[f"{key}_mean"], row[f"{key}_std"]), digits))
            cells.append(_pm(paper[m][key], 2) if m in paper else "-")
        rows.append(cells)
    n = len(grid["x"])
    side = grid["x"][-1] - grid["x"][0]
    title = (
        f"Table II: extrapolation grid, {n} × {n} start frames over {side:g} m × {side:g} m "
        f"centred on ({(grid['x'][0] + grid['x'][-1]) / 2:g}, "
        f"{(grid['y'][0] + grid['y'][-1]) / 2:g}), goal fixed; mean ± std over the grid."
    )
    return format_table(header, rows, title=title)


def generalisation_text(result):
    """The generalisation tests: constraint error (start + end box) and end-point error.

    Parameters
    ----------
    result : dict
        Output of :func:`~sklearn_tpgmr.experiments.generalisation_tests`.

    Returns
    -------
    text : str

    Examples
    --------
    >>> from sklearn_tpgmr import TPGMR
    >>> from sklearn_tpgmr.datasets import make_reaching
    >>> from sklearn_tpgmr.experiments import generalisation_tests, generalisation_text
    >>> data = make_reaching(n_demos=3, n_steps=50, random_state=0)
    >>> result = generalisation_tests(data.X, data.frames, {"TP-GMR": TPGMR()})
    >>> lines = generalisation_text(result).splitlines()
    >>> print(lines[1])  # doctest: +NORMALIZE_WHITESPACE
    method goal rotated 120°  goal rotated 240°  goal 90°, start 270°
    >>> lines[-1].split()[0], lines[-1].count(" / ")  # a "start+goal / end-point" cell a test
    ('TP-GMR', 3)
    """
    names = result["names"]
    header = [["method"] + names]
    rows = []
    for m, row in result["methods"].items():
        cells = [m]
        for i in range(len(names)):
            s, e = row["constraint_error_per_box"][i]
            cells.append(f"{s}+{e} / {row['start_end_error'][i].mean():.3f}")
        rows.append(cells)
    title = (
        "Generalisation tests (paper Fig. 6): constraint error of the start box + the goal box / "
        "end-point error; low means the trajectory leaves and enters along the rotated frames."
    )
    return format_table(header, rows, title=title)
