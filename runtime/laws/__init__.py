"""Control laws evaluated online from an artifact: one reader per kind, keyed by the kind."""

from runtime.laws import (adaptive, cooperative, cooperative_control, cooperative_neural,
                          cooperative_robust, fdi,
                          game, lpv, lti, markov, markov_robot, neural, recovery,
                          underactuated_adaptive)

LAWS = {
    "hinf": lti.hinf_law,
    "h2": lti.h2_law,
    "game_hinf": game.game_hinf_law,
    "game_mixed": game.game_mixed_law,
    "adaptive_hinf": adaptive.adaptive_hinf_law,
    "neural_hinf": neural.neural_hinf_law,
    "lpv_sf": lpv.lpv_sf_law,
    "lpv_of": lpv.lpv_of_law,
    "underactuated_game": recovery.underactuated_game_recovery_law,   # phases, after a nominal stage if any
    "mjls_h2": markov_robot.dispatching("mjls_h2", markov.mjls_h2_law),
    "mjls_hinf": markov_robot.dispatching("mjls_hinf", markov.mjls_hinf_law),
    "mjls_mixed": markov_robot.dispatching("mjls_mixed", markov.mjls_mixed_law),
    "dlcc": cooperative.dlcc_capacity,       # an analysis: loads a LoadCapacity, not a law
    "mjls_of": markov_robot.dispatching("mjls_of", markov.mjls_of_law),
    "cooperative_hybrid": cooperative_control.hybrid_law,
    "fdi_cooperative": fdi.fdi_law,
    "underactuated_lpv": recovery.underactuated_lpv_recovery_law,
    "cooperative_game": cooperative_robust.cooperative_game_law,
    "cooperative_lpv": cooperative_robust.cooperative_lpv_law,
    "cooperative_neural": cooperative_neural.cooperative_neural_law,
    "underactuated_adaptive": underactuated_adaptive.underactuated_adaptive_law,
    "underactuated_neural": underactuated_adaptive.underactuated_neural_law,
}
