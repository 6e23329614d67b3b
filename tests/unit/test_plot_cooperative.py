"""The load-pose and squeeze figure of the cooperative artifacts names the book's figure of
that kind, configuration and path (Chapters 7–9), not always Figs. 7.7–7.8."""

from pathlib import Path

import matplotlib.pyplot as plt
import pytest

import runtime
import synth.plot as plot
from synth.plot import load_figure_source, plot_cooperative
from tests.unit.kind_spec_helpers import built, rewritten, with_changes
from tests.unit.test_cooperative_arc import SPECS

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def _titles(artifact, tmp_path, monkeypatch) -> dict:
    """{file name: suptitle} of the figures plot_cooperative makes for ``artifact`` (not
    rendered: the test reads the title only)."""
    titles = {}

    def recording(fig, path):
        titles[Path(path).name] = fig._suptitle.get_text()
        plt.close(fig)
        return Path(path)
    monkeypatch.setattr(plot, "_save", recording)
    plot_cooperative(artifact, tmp_path)
    return titles


#: Golden artifacts and the book's figure of their load pose and squeeze forces (captions of
#: Figs. 7.7–7.8, 8.3–8.4 and 8.6, 9.4–9.8, 9.10–9.11).
GOLDEN = [("ch7_hybrid_disc", "Figs. 7.7–7.8"), ("ch8_reconfig_cubic", "Figs. 8.3, 8.4, 8.6"),
          ("ch9_lpv_full", "Fig. 9.4"), ("ch9_game_full", "Fig. 9.5"),
          ("ch9_lpv_passive", "Figs. 9.6, 9.8"), ("ch9_game_passive", "Fig. 9.7"),
          ("ch9_neural_arc_full", "Fig. 9.10"), ("ch9_neural_arc_passive", "Fig. 9.11")]


@pytest.mark.parametrize("name, figure", GOLDEN, ids=[g[0] for g in GOLDEN])
def test_the_load_figure_names_the_books_figure_of_the_artifact(name, figure):
    artifact = runtime.read_artifact(ARTIFACTS / f"{name}.h5", allow_unverified=True)
    assert load_figure_source(artifact) == figure


def test_an_arc_game_plot_names_the_table_of_sect_9_8(tmp_path, monkeypatch):
    """End to end: a short game run on the arc with A1 passive is titled with Table 9.6 (the
    book has no figure of it)."""
    data = with_changes(SPECS["ch9_game_arc_passive"], (("name",), "arc_plot"),
                        (("simulation", "duration"), 0.1))
    artifact = runtime.read_artifact(built(data, tmp_path))
    titles = _titles(artifact, tmp_path / "plots", monkeypatch)
    assert titles == {"arc_plot_load.png": "arc_plot: load pose and squeeze forces "
                                           "(Sect. 9.8, Table 9.6)"}


def test_a_combination_the_book_does_not_run_names_the_chapter(tmp_path):
    """The neural design forged onto no arc: the book has no such figure, the title says Chap. 9."""
    def no_arc(root):
        del root.get("problem").items["arc_center"]
    forged = rewritten(ARTIFACTS / "ch9_neural_arc_full.h5", tmp_path, no_arc)
    assert load_figure_source(runtime.read_artifact(forged, allow_unverified=True)) == "Chap. 9"
