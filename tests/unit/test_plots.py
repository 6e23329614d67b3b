"""``synth plot``: every golden artifact plots; the figures hold the panels, titles and legends
a user reads (checked on matplotlib's objects, the indexes against an independent quadrature)."""

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import simpson

import runtime
from synth.cli import main
from synth.plot import (CROSSOVER_DECADES, phase_starts, plot_artifact, runs_figure,
                        sensitivity_figure, stored_runs)
from tests.unit.test_lti_kind import EXPLICIT

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
GOLDEN = sorted(ARTIFACTS.glob("*.h5"))
#: Explicit plants that store no simulation: nothing to plot.
NOTHING_TO_PLOT = {"lpv_wu96", "mjls_hinf_two_mode", "mjls_mixed_two_mode",
                   "mjls_multiplier_accelerator", "mjls_of_two_mode"}


def _read(name):
    return runtime.read_artifact(ARTIFACTS / f"{name}.h5", allow_unverified=True)


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_every_golden_artifact_plots_into_non_trivial_pngs(path, tmp_path):
    out = tmp_path / "plots"
    artifact = runtime.read_artifact(path, allow_unverified=True)
    written = plot_artifact(artifact, out)
    if path.stem in NOTHING_TO_PLOT and not artifact.root.has("simulation"):
        assert written == [] and not out.exists()
        return
    assert written
    for png in written:
        assert png.parent == out and png.name.startswith(path.stem)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 30_000
        _assert_one_inked_column_per_case(png, png.name[len(path.stem) + 1:-4], artifact)


#: Inches per case column of the figures drawn per case, and the least width (synth.plot*).
_COLUMN_INCHES = {"simulation": 4.6, "markov": 4.8, "load": 5.5, "fdi": 5.5}


def _assert_one_inked_column_per_case(png, figure, artifact):
    """The PNG is a 110 dpi image that is not blank; a figure drawn per case is as wide as
    its number of stored cases asks (those with the figure's data), and each case's column
    of the image has ink (non-white pixels) in it."""
    import matplotlib.image as mpimg

    image = mpimg.imread(png)[..., :3]
    ink = np.any(image < 0.9, axis=-1)
    assert ink.mean() > 0.02, f"{png.name}: {ink.mean():.3%} of the pixels drawn"
    if figure not in _COLUMN_INCHES:
        return
    data = {"simulation": ("t", "z"), "markov": ("markov_state",), "load": ("t",), "fdi": ("fdi_fault",)}
    cases = [g for g in artifact.root.get("simulation").items.values()
             if hasattr(g, "items") and any(k in g.items for k in data[figure])]
    assert image.shape[1] == round(max(_COLUMN_INCHES[figure] * len(cases), 7.0) * 110)
    for strip in np.array_split(ink, len(cases), axis=1):
        assert strip.mean() > 0.02


def _independent_indexes(group):
    """L2[x̃] (2.23) and E[τ] (2.24) from the stored trajectories by Simpson's rule."""
    t_r = float(group.attrs["t_r"])
    t = group.items["t"]
    keep = t <= t_r + 1e-12
    x = np.hstack([group.items["q_ref"] - group.items["q"], group.items["qd_ref"] - group.items["qd"]])[keep]
    l2 = np.sqrt(simpson(np.sum(x**2, axis=1), x=t[keep]) / t_r)
    e_tau = np.sum(simpson(np.abs(group.items["tau"][keep]), x=t[keep], axis=0))
    return l2, e_tau


def _number_after(label, text):
    m = re.search(re.escape(label) + r" = ([0-9.eE+-]+)", text)
    assert m, f"{label!r} not in {text!r}"
    return float(m.group(1))


@pytest.mark.parametrize("name, ncases, rows", [("ch6_motivation", 3, 3), ("ch2_hinf", 2, 4)])
def test_simulation_figure_has_the_panels_titles_and_legends(name, ncases, rows):
    artifact = _read(name)
    runs = stored_runs(artifact)
    fig = runs_figure(runs, name)
    try:
        axes = np.array(fig.axes).reshape(rows, ncases)
        assert name in fig._suptitle.get_text()
        sim = artifact.root.get("simulation")
        for col, case in enumerate(runs):
            title = axes[0, col].get_title()
            assert case.replace("_", " ") in title
            l2, e_tau = _independent_indexes(sim.get(case))
            assert _number_after(r"$L_2[\tilde x]$", title) == pytest.approx(l2, rel=2e-3)
            assert _number_after(r"$E[\tau]$", title) == pytest.approx(e_tau, rel=2e-3)
            assert "rad" not in axes[1, col].get_ylabel() and axes[1, 0].get_ylabel().endswith("(deg)")
            # the error panel shows q^d − q in degrees: its lines are that, not positions (drawn
            # through the samples of each pixel column that reach its extent: the first and the
            # last sample, and the extremes, are among them)
            t = runs[case].t
            err = np.rad2deg(runs[case].q_ref - runs[case].q)
            for j, line in enumerate(axes[1, col].get_lines()[:err.shape[1]]):
                k = np.searchsorted(t, line.get_xdata())
                np.testing.assert_array_equal(line.get_xdata(), t[k])
                np.testing.assert_allclose(line.get_ydata(), err[k, j])
                assert (k[0], k[-1]) == (0, t.size - 1)
                assert (line.get_ydata().min(), line.get_ydata().max()) == (err[:, j].min(), err[:, j].max())
        labels = {row: [t.get_text() for t in axes[row, 0].get_legend().get_texts()] for row in range(3)}
        assert labels[0] == ["$q_1$", "$q_2$", "$q_3$", "reference $q^d$"]
        assert labels[1] == [f"$q^d_{j} - q_{j}$" for j in (1, 2, 3)]
        assert labels[2] == [rf"$\tau_{j}$" for j in (1, 2, 3)]
        if rows == 4:
            assert axes[3, 0].get_ylabel().startswith("disturbance torque")
            assert [t.get_text() for t in axes[3, 0].get_legend().get_texts()] == ["$d_1$", "$d_2$", "$d_3$"]
            assert not axes[3, 1].get_lines()  # the case without disturbance says so instead
            assert "no disturbance" in axes[3, 1].texts[0].get_text()
        if name == "ch6_motivation":       # the fault is marked on the faulty cases
            marks = [t.get_text() for t in axes[0, 1].texts]
            assert "t_f (joint 2)" in marks
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def _crossing(w, s):
    """Where 20 log10 s first reaches 0 dB, by linear interpolation in log ω (independent code)."""
    db = 20 * np.log10(s)
    k = int(np.argmax(db >= 0))
    return 10 ** np.interp(0.0, db[k - 1:k + 1], np.log10(w[k - 1:k + 1]))


def test_sensitivity_figure_is_centred_on_the_crossover_and_names_the_artifact():
    artifact = _read("ch2_hinf")
    cert = artifact.root.get("certificate")
    w = cert.items["frequency"]
    wc = _crossing(w, cert.items["S_sigma"])
    fig = sensitivity_figure(cert, "ch2_hinf")
    try:
        assert len(fig.axes) == 2
        for ax in fig.axes:
            assert "ch2_hinf" in ax.get_title()
            lo, hi = ax.get_xlim()
            shown = ax.get_lines()[0].get_xdata()
            assert shown.min() >= wc * 10 ** -(CROSSOVER_DECADES + 0.05)
            assert shown.max() <= wc * 10 ** (CROSSOVER_DECADES + 0.05)
            assert shown.size < w.size            # the stored grid spans 1e-7..1e5 rad/s
            assert lo < wc < hi
            labels = [t.get_text() for t in ax.get_legend().get_texts()]
            assert any(f"{wc:.3g}" in label for label in labels)
        assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()][:2] == [
            r"$\bar\sigma(S)$", r"$|W_e^{-1}|$"]
        assert [t.get_text() for t in fig.axes[1].get_legend().get_texts()][:2] == [
            r"$\bar\sigma(T)$", r"$|W_\Delta^{-1}|$"]
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_plot_says_when_there_is_nothing_to_plot(tmp_path, capsys):
    """A robot design without weights or simulation (game_hinf) and lpv_wu96 while it stores
    no simulation: one line, exit 0, no folder created."""
    text = (ARTIFACTS.parent / "specs" / "ch3_game_hinf.yaml").read_text()
    spec = tmp_path / "bare_game.yaml"
    spec.write_text(text[:text.index("simulation:")].replace("name: ch3_game_hinf", "name: bare_game"))
    assert main(["build", str(spec), "--out", str(tmp_path / "built")]) == 0
    capsys.readouterr()
    artifacts = [tmp_path / "built" / "bare_game.h5"]
    if not _read("lpv_wu96").root.has("simulation"):
        artifacts.append(ARTIFACTS / "lpv_wu96.h5")
    for artifact in artifacts:
        out = tmp_path / f"plots_{artifact.stem}"
        assert main(["plot", str(artifact), "-o", str(out)]) == 0
        lines = capsys.readouterr().out.strip().splitlines()
        assert len(lines) == 1 and "nothing to plot" in lines[0] and str(artifact) in lines[0]
        assert not out.exists()


def test_explicit_hinf_without_simulation_plots_its_frequency_response(tmp_path):
    """An explicit hinf plant without a simulation section still has its closed loop: the
    frequency response against γ is drawn, and nothing else."""
    spec = tmp_path / "explicit_hinf.yaml"
    spec.write_text(EXPLICIT.format(kind="hinf", name="explicit_hinf"))
    assert main(["build", str(spec), "--out", str(tmp_path / "built")]) == 0
    written = plot_artifact(runtime.read_artifact(tmp_path / "built" / "explicit_hinf.h5"), tmp_path / "p")
    assert [p.name for p in written] == ["explicit_hinf_frequency.png"]


def test_phase_changes_are_marked_where_the_brake_locks_the_passive_joint():
    """Chapter 5 runs (as Figs. 5.2–5.9): the supervisor's phase change is marked at the time
    the scenario's event log records the brake of joint 2 and the stored switch time says."""
    artifact = _read("ch5_apa_game")
    runs = stored_runs(artifact)
    fig = runs_figure(runs, "ch5_apa_game")
    try:
        for col, (case, run) in enumerate(runs.items()):
            brake = [e.time for e in run.events if e.what == "brake_engaged" and e.joint == 1]
            assert len(brake) == 1
            switches = phase_starts(run.t, run.law)
            assert [p for _, p in switches] == [2]
            assert switches[0][0] == pytest.approx(brake[0], abs=1e-9)
            assert switches[0][0] == pytest.approx(run.indexes["switch_time_1"], abs=1e-9)
            marks = [t.get_text() for t in fig.axes[col].texts]
            assert "phase 2" in marks and "brake engaged (joint 2)" in marks
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def test_markov_figure_states_and_marks_follow_table_6_3_and_the_detection_delay():
    """Figs. 6.7-6.17: the realized Markov state is the detected one, except between the
    fault and its detection, where it is the same linearization point in block APA_u: the
    detected state + 8 (Table 6.3 numbers AAA 1-8, APA_u 9-16, APA_l 17-24).  The marks are
    the stored fault time, the detection at the first 50 ms control sample after the stored
    detection delay, and the APA_u -> APA_l phase change at the stored brake event."""
    from synth.plot import markov_figure, markov_runs
    a = _read("ch6_apa_h2_detected")
    (name, r), = markov_runs(a).items()
    g = a.root.get(f"simulation/{name}")
    t_f = 2.5
    t_d = np.ceil((t_f + float(g.attrs["detection_delay"])) / 0.05 - 1e-9) * 0.05
    brake = float(g.items["events"].items["time"][list(g.items["events"].items["what"]).index("brake_engaged")])
    assert [round(t, 9) for t, _ in r.marks] == [t_f, round(t_d, 9), brake]
    known = np.isfinite(r.detected)
    window = known & (r.t >= t_f) & (r.t < t_d - 1e-9)
    assert window.any()
    np.testing.assert_array_equal(r.realized[window], r.detected[window] + 8)
    np.testing.assert_array_equal(r.realized[known & ~window], r.detected[known & ~window])
    fig = markov_figure({name: r}, "ch6_apa_h2_detected")
    try:
        ax_q, ax_s, ax_t = fig.axes[:3]
        assert [line.get_label() for line in ax_s.get_lines()[:2]] == ["realized", "detected (law)"]
        assert ax_s.get_ylabel() == "Markov state" and "torque" in ax_t.get_ylabel()
        assert sum(1 for x in ax_q.get_lines() if x.get_linestyle() == ":") == 3
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)
