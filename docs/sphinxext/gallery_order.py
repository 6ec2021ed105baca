"""Order of the gallery: from a first fit to deployment, then anything new by file name."""

ORDER = [
    "plot_quick_start.py",
    "plot_compare_methods.py",
    "plot_alpha_vs_gamma.py",
    "plot_extrapolation_grid.py",
    "plot_tuning_gamma.py",
    "plot_choosing_n_components.py",
    "plot_model_and_samples.py",
    "plot_extrapolation_score.py",
    "plot_lqt_tracking.py",
    "plot_sawyer_pipeline.py",
    "plot_save_load.py",
]


class GalleryOrder:
    """Sort key for sphinx-gallery's ``within_subsection_order``."""

    def __init__(self, src_dir):
        self.src_dir = src_dir

    def __call__(self, filename):
        rank = ORDER.index(filename) if filename in ORDER else len(ORDER)
        return f"{rank:03d}{filename}"
