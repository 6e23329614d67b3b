"""SB10AD's answers (python-control's ``hinfsyn``) on the fixed plants of ``test_hinfsyn``,
recorded in ``tests/data/sb10ad_reference.json`` so that the cross-check does not re-run
SLICOT on every plant at every run (SB10AD is 99.7 % of those tests' time: 7.8 s on DIS5
against 19 ms for our ``hinfsyn``).

What is recorded per plant is SB10AD's γ estimate and its controller (A, B, C, D); the
achieved norm of that controller's closed loop is still computed by the test.  The plants are
fixed data (COMPleib) or seeded (``random_plant``), so the answers change only with SLICOT;
``test_recording_is_what_sb10ad_returns`` re-runs SB10AD on a few of them at every run and
compares.  Re-record after changing the plants or the installed slycot:

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python tests/crosscheck/sb10ad_reference.py
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synth.lti import StateSpace

RECORDING = Path(__file__).resolve().parents[1] / "data" / "sb10ad_reference.json"
MATRICES = ("A", "B", "C", "D")


@dataclass(frozen=True)
class Sb10adAnswer:
    """SB10AD's γ estimate and the controller it returned."""

    gamma: float
    K: StateSpace


def sb10ad(P) -> Sb10adAnswer:
    """SB10AD on plant ``P`` (a :class:`synth.plant.Plant`), through ``control.hinfsyn``."""
    import control

    K, _, gamma, _ = control.hinfsyn(control.ss(P.A, P.B, P.C, P.D), P.nmeas, P.ncon)
    return Sb10adAnswer(float(gamma), StateSpace(K.A, K.B, K.C, K.D))


def _encoded(answer: Sb10adAnswer) -> dict:
    matrices = {m: np.asarray(getattr(answer.K, m)) for m in MATRICES}
    return {"gamma": answer.gamma, "shapes": {m: list(a.shape) for m, a in matrices.items()},
            **{m: a.ravel().tolist() for m, a in matrices.items()}}


def _decoded(entry: dict) -> Sb10adAnswer:
    K = StateSpace(*(np.array(entry[m], float).reshape(entry["shapes"][m]) for m in MATRICES))
    return Sb10adAnswer(float(entry["gamma"]), K)


def recorded() -> dict[str, Sb10adAnswer]:
    """The recorded answers by plant name (``seed<k>`` for ``random_plant(k)``)."""
    return {name: _decoded(entry) for name, entry in json.loads(RECORDING.read_text())["plants"].items()}


def main() -> None:
    """Record SB10AD's answers on the random and COMPleib plants of ``test_hinfsyn``."""
    sys.path.insert(0, str(Path(__file__).parent))
    import control
    import slycot
    import test_hinfsyn as cross

    plants = {f"seed{s}": cross.random_plant(s) for s in cross.RANDOM_SEEDS}
    plants.update({n: cross.COMPLEIB[n] for n in cross.COMPLEIB_CHECKED})
    answers = {name: _encoded(sb10ad(P)) for name, P in sorted(plants.items())}
    write_recording(answers, {"control": control.__version__, "slycot": slycot.__version__})
    print(f"{len(answers)} plants recorded in {RECORDING}")


def write_recording(answers: dict[str, dict], versions: dict[str, str]) -> None:
    """Write the encoded ``answers`` and the library ``versions`` as JSON, one plant a line."""
    lines = [f"{json.dumps(name)}: {json.dumps(entry)}" for name, entry in sorted(answers.items())]
    RECORDING.write_text(json.dumps(versions)[:-1] + ', "plants": {\n' + ",\n".join(lines) + "\n}}\n")


if __name__ == "__main__":
    main()
