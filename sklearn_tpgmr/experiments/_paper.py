"""The paper's published figures for the reaching task (Sena, Michael and Howard, IROS 2019)."""

#: Table I: exhaustive leave-one-out error on PbDlib's Data02, ``method: (mean, std)`` over the
#: four folds. The caption says RMSE; the authors' code computes the mean over steps of the
#: Euclidean error (see :doc:`/departures`), so it is compared with that metric.
TABLE_I = {
    "TP-GMR": (0.279, 0.146),
    "αTP-GMR": (0.197, 0.112),
    "mPGMM": (0.270, 0.140),
}

#: Table II: the extrapolation grid, ``method: {criterion: (mean, std)}`` over the grid points.
TABLE_II = {
    "TP-GMR": {
        "constraint_error": (19.34, 2.59),
        "end_point_error": (1.10, 0.74),
        "path_length": (9.53, 3.68),
    },
    "αTP-GMR": {
        "constraint_error": (1.00, 0.00),
        "end_point_error": (0.04, 0.00),
        "path_length": (9.73, 3.40),
    },
    "mPGMM": {
        "constraint_error": (18.00, 2.76),
        "end_point_error": (1.03, 1.30),
        "path_length": (10.66, 4.84),
    },
}

#: Where and why a reproduction's figures differ from the paper's (printed by the command line),
#: one string per point.
DIFFERENCES = (
    "Table I: the paper's 'RMSE' is the mean Euclidean error over steps (the authors' code); the "
    "true RMSE is printed too. With the authors' settings TP-GMR matches the paper exactly on "
    "Data02 (0.279 ± 0.146); αTP-GMR gives about 0.210 ± 0.125 where the paper prints "
    "0.197 ± 0.112, which is also what the authors' released code gives, so the paper's figure "
    "likely came from a different version of that code.",
    "Table II, set-up: the paper gives neither the grid spacing nor the start orientations; here "
    "the grid is regular (41 × 41, 21 × 21 with --quick) and every start frame takes the demos' "
    "mean orientation (polar factor of their mean A, at their mean scale). Data02 is reversed in "
    "time so that the fixed frame at (-0.8, -0.8) is the goal, as the paper describes it.",
    "Table II, constraint error: the boxes are the tight axis-aligned bounds, in the start / goal "
    "frame, of the first / last 10 points of every demo, and all points of a trajectory are "
    "counted; the error is the sum of |count - 10| over the two boxes. Demos that move at "
    "different speeds put more than 10 points in a tight box (on Data02 one demo lingers at its "
    "goal and scores 27 itself), so even a copy of the demos does not score 0, and the paper's "
    "constant 1.00 for αTP-GMR is out of reach with this definition (about 4 here, from the "
    "goal box).",
    "Table II, path length: the paper's means (about 9.5 m) are what a grid about twice as wide "
    "gives: on Data02 a 20 m × 20 m grid gives 10.2 ± 4.0 (TP-GMR) and 10.1 ± 3.8 (αTP-GMR) "
    "against the paper's 9.53 ± 3.68 and 9.73 ± 3.40, while the stated 10 m × 10 m gives about "
    "5.4. The paper's grid was probably ±10 m; the stated size is used here.",
    "Table II, TP-GMR's end-point error has the paper's pattern (small along the line of the "
    "demonstrated starts, growing away from it) but is smaller than its 1.10 ± 0.74 (about 0.3 "
    "here, 0.6 on a 20 m grid); the rest of the gap is not explained by anything the paper states.",
    "mPGMM: the paper does not say which task parameters it used; PbDlib's demos offer positions "
    "only or positions and orientations. Positions only are used here: on Data02 both give the "
    "same leave-one-out error, but with 4 demonstrations and 13 parameters the orientation "
    "variant extrapolates wildly on the grid (end-point errors near 10 m against the paper's "
    "1.03). On make_reaching, where the start orientation matters, positions only is poor in "
    "leave-one-out too.",
    "Generalisation tests: the paper does not give the base situation; here the start frame sits "
    "at the demos' mean start with their mean orientation, and the rotations are about each "
    "frame's own origin.",
)
