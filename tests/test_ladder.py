"""The ladder across the paper's edge: its levels in the core, and the figure's choice of each
law's best controller per level."""

from __future__ import annotations

from uam_gym import _core
from uam_gym.evaluation import figures


def test_the_ladder_levels_are_presets_between_randomized_and_the_hardware():
    presets = list(_core.PRESETS)
    assert [lv for lv in presets if lv in figures.LADDER] == list(figures.LADDER)
    assert presets.index("delayed") == presets.index("randomized") + 1
    assert presets.index("limited") < presets.index("actuated")


def test_the_law_of_a_controller_name():
    for name, law in [("paper", "paper"), ("paper:tsk", "paper"), ("tuned", "paper"),
                      ("pd:kfri", "pd"), ("tuned-pd", "pd"), ("geometric", "geometric"),
                      ("tuned-geometric", "geometric"), ("residual-ppo", None),
                      ("sac-residual", None)]:
        assert figures.law_of(name) == law, name


def _c(terminated, rmse):
    return {"terminated": {"estimate": terminated, "lo": max(terminated - 0.1, 0.0),
                           "hi": min(terminated + 0.1, 1.0)},
            "mean": {"pos_rmse_cm": {"estimate": rmse}}}


def test_each_law_is_shown_by_its_best_real_controller(tmp_path):
    block = {"controllers": {
        "paper": _c(0.5, 9.0), "paper:none": _c(0.2, 30.0), "paper:oracle": _c(0.0, 0.1),
        "pd": _c(0.0, 6.0), "tuned-pd": _c(0.0, 5.0), "pd:kfri": _c(1.0, None),
        "geometric": _c(0.1, 1.0), "tuned-geometric": _c(0.0, 8.0),
        "residual-ppo": _c(0.0, 0.01)}}
    best = {law: name for law, (name, _) in figures._best_per_law(block).items()}
    # survival first (paper:none beats paper; the oracle is not a real estimator), then RMSE
    # (tuned-pd over pd), survival over RMSE (tuned-geometric over geometric); no policy
    assert best == {"paper": "paper:none", "pd": "tuned-pd", "geometric": "tuned-geometric"}
    summary = {"scenarios": {"randomized": block, "delayed": block}}
    assert figures.fig_ladder(summary, tmp_path / "ladder.png").is_file()
    assert figures.fig_ladder({"scenarios": {"randomized": block}}, tmp_path / "x.png") is None
