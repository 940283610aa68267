"""The paper's published numbers (``../shared/paper/MHHTOF-paper.tex``), as data, for the report's side-by-side
columns. Copied from the tables as printed; the notes say where the paper contradicts itself.

Which of our variants stands for which of the paper's algorithms (``PAPER_ROW_OF``): ``lstm-resb`` is its
LSTM-ResB-PPO; its "PPO Baseline [6]" is plain PPO, our ``ppo-mlp`` (SB3's MLP 64-64). ``frenetix-rl``,
``lstm8`` and ``resb`` have no row in the paper; its bi-LSTM, RNN, bi-RNN, GRU and bi-GRU variants are not
trainable here (sb3-contrib's RecurrentPPO has only a unidirectional LSTM: trainer/variants.py).

The paper's numbers are from CommonRoad vehicle scenarios; the pedestrian profile has no counterpart in it.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Our variant -> the paper's algorithm name (Tables 6-8, 10).
PAPER_ROW_OF: dict[str, str] = {"lstm-resb": "LSTM-ResB PPO", "ppo-mlp": "PPO Baseline"}
#: The paper's algorithm -> ours.
VARIANT_OF_PAPER_ROW: dict[str, str] = {v: k for k, v in PAPER_ROW_OF.items()}


@dataclass(frozen=True)
class CurveRow:
    """One row of Table 6 (reward) or Table 7 (episode length): None for the paper's "-"."""

    algorithm: str
    cs: float | None
    fp: float
    cp: float | None
    pr: float | None
    mr: float | None
    nf: int

    def as_dict(self) -> dict[str, float | int | None]:
        return {"CS": self.cs, "FP": self.fp, "CP": self.cp, "PR": self.pr, "MR": self.mr, "NF": self.nf}


#: Table 6, mean reward.
TABLE6: tuple[CurveRow, ...] = (
    CurveRow("PPO Baseline", 1_000_000, 822.301, 855.022, 869.986, 841.548, 0),
    CurveRow("LSTM-ResB PPO", 520_000, 861.138, 861.055, 877.502, 851.776, 1),
    CurveRow("bi-LSTM-ResB PPO", 1_560_000, -2541.737, 893.035, 895.653, 889.659, 0),
    CurveRow("RNN-ResB PPO", 960_000, -4683.867, -4683.656, -4680.461, -4683.867, 0),
    CurveRow("bi-RNN-ResB PPO", 1_520_000, -4695.173, -4802.599, -4782.936, -4815.568, 2),
    CurveRow("GRU-ResB PPO", None, 185.280, None, None, None, 5),
    CurveRow("bi-GRU-ResB PPO", None, -4687.911, None, None, None, 7),
)
#: Table 7, mean episode length (PR/MR are its PEL/MEL).
TABLE7: tuple[CurveRow, ...] = (
    CurveRow("PPO Baseline", 1_000_000, 147, 147, 147, 147, 0),
    CurveRow("LSTM-ResB PPO", 520_000, 147, 147, 147, 147, 1),
    CurveRow("bi-LSTM-ResB PPO", 1_560_000, 127.438, 147, 147, 147, 0),
    CurveRow("RNN-ResB PPO", 960_000, 115, 115, 115, 115, 0),
    CurveRow("bi-RNN-ResB PPO", 1_520_000, 116.688, 114, 114, 114, 2),
    CurveRow("GRU-ResB PPO", None, 143.188, None, None, None, 5),
    CurveRow("bi-GRU-ResB PPO", None, 114.688, None, None, None, 7),
)
TABLE6_NOTE = ("the paper's text gives the PPO baseline's FP as 852.301, its Table 6 as 822.301 (the table's "
               "value is shown)")

#: Table 8, cost and risk of the best models: (avg cost mean, avg cost variance, avg ego risk, avg obstacle risk).
TABLE8: dict[str, tuple[float, float, float, float]] = {
    "PPO Baseline": (0.166472, 0.102921, 4.848913e-4, 1.716621e-4),
    "LSTM-ResB PPO": (0.116065, 0.048067, 1.053492e-4, 3.336874e-5),
}

#: Table 10 per scenario: {our scenario: {algorithm: (goal reached, trajectory clusters, avg ego risk, avg cost)}}.
#: The paper spells the scenarios "ZAM_Junction-1_119_T-1" and "USA_Tanker-1_7_T-1" there (Table 9 and the
#: figures: ZAM_Tjunction-1_119_T-1, USA_Lanker-1_7_T-1). DEU_Lengede-21_1_T-15 is not available to us;
#: DEU_Salzwedel-80_1_T-2 is evaluated in its place and its paper columns are Lengede's.
TABLE10: dict[str, dict[str, tuple[int, int, float, float]]] = {
    "DEU_Salzwedel-80_1_T-2": {"PPO Baseline": (0, 152, 2.25395e-14, 6.6384),
                               "LSTM-ResB PPO": (1, 150, 8.4692e-16, 5.4286)},
    "ZAM_Tjunction-1_119_T-1": {"PPO Baseline": (1, 146, 9.7826e-05, 53.015),
                                "LSTM-ResB PPO": (1, 146, 8.9332e-05, 36.3689)},
    "USA_Lanker-1_7_T-1": {"PPO Baseline": (1, 13, 3.2864e-05, 31.5190),
                           "LSTM-ResB PPO": (1, 13, 3.2864e-05, 30.6837)},
}
#: Our Table 10 scenario -> the scenario the paper evaluated (differs only for the substitute).
PAPER_SCENARIO_OF: dict[str, str] = {"DEU_Salzwedel-80_1_T-2": "DEU_Lengede-21_1_T-15",
                                     "ZAM_Tjunction-1_119_T-1": "ZAM_Tjunction-1_119_T-1",
                                     "USA_Lanker-1_7_T-1": "USA_Lanker-1_7_T-1"}
SUBSTITUTES: dict[str, str] = {ours: theirs for ours, theirs in PAPER_SCENARIO_OF.items() if ours != theirs}

#: The paper's headline claims the report checks (issue 12).
CLAIMED_CS = {"LSTM-ResB PPO": 520_000, "PPO Baseline": 1_000_000}


def relative_change(new: float, old: float) -> float:
    """(new - old) / |old|: -0.303 for the paper's 0.166472 -> 0.116065."""
    return (new - old) / abs(old)


__all__ = ["PAPER_ROW_OF", "VARIANT_OF_PAPER_ROW", "CurveRow", "TABLE6", "TABLE7", "TABLE6_NOTE", "TABLE8",
           "TABLE10", "PAPER_SCENARIO_OF", "SUBSTITUTES", "CLAIMED_CS", "relative_change"]
