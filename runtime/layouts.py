"""The artifact layout of every kind (``runtime.layout``), the single declaration that synth's
writer and loader, the runtime laws and ``docs/artifact-format.md`` use.

Dimensions: n joints; nx, nk states of plant and controller; ny, nu measured outputs and
controls; G grid points, m scheduling parameters, M and My basis functions (LPV); h hidden
neurons per network; P control phases and na active joints (underactuated kinds).
"""

from __future__ import annotations

from runtime.layout import AnyStored, AttrIs, Entry, Layout, Part, Present

F, I, B, S = "float64", "int64", "bool", "str"


def robot_part(when: Present | None = None) -> Part:
    """/problem/robot: the controller's nominal planar arm (``runtime.stored``)."""
    g = "problem/robot"
    return Part((
        Entry(f"{g}/masses", F, ("n",), "kg", "link masses"),
        Entry(f"{g}/lengths", F, ("n",), "m", "link lengths"),
        Entry(f"{g}/coms", F, ("n",), "m", "distance of each link's centre of mass from its joint"),
        Entry(f"{g}/inertias", F, ("n",), "kg m²", "link inertias about the centre of mass"),
        Entry(f"{g}/viscous_friction", F, ("n",), "N m s/rad", "viscous friction coefficients"),
        Entry(g, S, (), "", "`planar_arm`", attr="model"),
        Entry(g, F, (), "m/s²", "gravity", attr="gravity"),
        Entry(g, F, (), "kg", "payload at the tip", attr="payload")), when)


#: The optional per-joint torque limit every robot law clips its torque to (``runtime.laws.limits``).
TORQUE_LIMIT = Part((
    Entry("problem/torque_limit", F, ("n",), "N m", "|τ_i| ≤ limit_i, applied by the law "
          "(`controller.torque_limit`); the command reports `saturated` joints", bound="> 0"),),
    Present("problem/torque_limit"))


def _state_space(group: str, meaning: str) -> tuple[Entry, ...]:
    return (Entry(f"{group}/A", F, ("nk", "nk"), "", meaning),
            Entry(f"{group}/B", F, ("nk", "ny"), "", "input matrix, from y"),
            Entry(f"{group}/C", F, ("nu", "nk"), "", "output matrix, to u"),
            Entry(f"{group}/D", F, ("nu", "ny"), "", "feedthrough, u = K y"))


_CT = Present("problem/computed_torque")
#: ``hinf``, ``h2``: the generalized plant of Chapter 2 (Eqs. 2.15–2.19) or an explicit one.
LTI_PLANT = Part((
    Entry("problem/P", I, (), "", "y = the last nmeas outputs of P", attr="nmeas",
          bound="> 0", defines="ny"),
    Entry("problem/P", I, (), "", "u = the last ncon inputs of P", attr="ncon",
          bound="> 0", defines="nu"),
    Entry("problem/P/A", F, ("nx", "nx"), "", "generalized plant x' = Ax + B[w; u]"),
    Entry("problem/P/B", F, ("nx", "ni"), "", "inputs [w; u]"),
    Entry("problem/P/C", F, ("no", "nx"), "", "outputs [z; y] = Cx + D[w; u]"),
    Entry("problem/P/D", F, ("no", "ni"), "", "feedthrough")))
#: ``hinf``: the γ-iteration's range and the γ the controller was built for.
GAMMA_SEARCH = Part((
    Entry("problem", F, (), "", "γ search: lower end", attr="gamma_min", bound=">= 0"),
    Entry("problem", F, (), "", "γ search: upper end", attr="gamma_max", bound="> 0"),
    Entry("problem", F, (), "", "γ search: relative tolerance", attr="gamma_rtol", bound="> 0"),
    Entry("solution", F, (), "", "the γ the controller was built for", attr="gamma_bound",
          bound="> 0")))
#: The computed-torque loop (2.3)–(2.4) of a robot-derived ``hinf``/``h2`` design.
COMPUTED_TORQUE = (Part((
    Entry("problem/computed_torque/Kp", F, ("n", "n"), "1/s²", "PD gain of the inner loop (2.4)"),
    Entry("problem/computed_torque/Kd", F, ("n", "n"), "1/s", "PD gain of the inner loop (2.4)"),
    Entry("problem/computed_torque/We", F, (3,), "", "weight (2.10) as (a, c, d) of "
          "W(s) = d + c/(s − a)"),
    Entry("problem/computed_torque/Wdelta", F, (3,), "", "weight (2.11), as We"),
    Entry("problem/computed_torque", F, (), "", "s_y: the outer loop reads y = s_y (q^d − q)",
          attr="output_scale", bound="> 0"),
    Entry("problem/computed_torque", S, (), "", "how We, Wdelta are laid out",
          attr="weight_layout")), _CT), robot_part(_CT))
#: The controller of ``hinf``/``h2``: continuous K and its discrete realization Kd.
LTI_SOLUTION = Part((
    Entry("solution", F, (), "", "achieved closed-loop ‖T_zw‖∞ (Hamiltonian method)",
          attr="gamma", bound="> 0"),
    *_state_space("solution/K", "continuous controller, u = K y (hinfsyn's sign)"),
    *_state_space("solution/Kd", "discrete realization the runtime runs"),
    Entry("solution/Kd", F, (), "s", "control period", attr="dt", bound="> 0"),
    Entry("solution/Kd", S, (), "", "discretization (`zoh`)", attr="method")))


def _game_solution(gains: tuple[Entry, ...]) -> Part:
    return Part((
        Entry("solution", F, (), "", "the γ designed for (inf for the H2 limit)", attr="gamma",
              bound="> 0", finite=False),
        Entry("solution", S, (), "", "how γ was obtained", attr="gamma_source"),
        Entry("solution", F, (), "s", "control period", attr="dt", bound="> 0"),
        Entry("solution/T0", F, ("2*n", "2*n"), "", "[[I, 0], [T11, T12]], Eq. (3.15) or (3.23)"),
        Entry("solution/R", F, ("n", "n"), "", "R of u* = −R⁻¹BᵀT0x̃ (3.14)"),
        *gains))


def game_hinf_parts() -> tuple[Part, ...]:
    """The H∞ design of Sect. 3.3.1: ``game_hinf`` and the base of the Chapter 4 kinds."""
    w = "problem/weights"
    return (robot_part(), Part((
        Entry(f"{w}/Q1", F, ("n", "n"), "", "factor Q1 of Q (3.17)"),
        Entry(f"{w}/Q2", F, ("n", "n"), "", "factor Q2 of Q (3.17)"),
        Entry(f"{w}/Q12", F, ("n", "n"), "", "cross block Q12 of Q (3.17)"),
        Entry(f"{w}/R", F, ("n", "n"), "", "control weight R as the spec gave it"),
        Entry(w, S, (), "", "`given`, `min` or `h2_limit`", attr="gamma_choice"))),
        Part((Entry(w, F, (), "", "relative margin of γ above sqrt(λmax(R))",
                    attr="gamma_margin", bound="> 0"),), AttrIs(w, "gamma_choice", "min")),
        _game_solution((Entry("solution/K", F, ("n", "n"), "", "K of (3.15): P of (3.12)"),)))


def game_mixed_parts() -> tuple[Part, ...]:
    """The mixed H2/H∞ design of Sect. 3.3.2."""
    w = "problem/weights"
    return (robot_part(), Part((
        Entry(f"{w}/Q1", F, ("2*n", "2*n"), "", "H∞ weight of J1 (3.20)"),
        Entry(f"{w}/Q2", F, ("2*n", "2*n"), "", "H2 weight of J2 (3.19)"),
        Entry(w, S, (), "", "`given` or `from_R`", attr="gamma_choice"))),
        Part((Entry(f"{w}/R", F, ("n", "n"), "", "the requested R γ was derived from (3.26)"),
              Entry(w, F, (), "", "accepted relative mismatch of R with (3.26)", attr="R_rtol",
                    bound="> 0")), AttrIs(w, "gamma_choice", "from_R")),
        _game_solution((Entry("solution/K1", F, ("n", "n"), "", "K1 of (3.24)"),
                        Entry("solution/K2", F, ("n", "n"), "", "K2 solving (3.22)"))))


def _region(gain: str, size: str, meaning: str) -> tuple[Entry, ...]:
    a = "problem/adaptation"
    return (Entry(f"{a}/{gain}", F, (size, size), "", meaning),
            Entry(f"{a}/theta0", F, (size,), "", "initial estimate"),
            Entry(a, F, (), "", "region θ̂ᵀθ̂ ≤ M_θ + δ of (4.7)", attr="M_theta", bound="> 0"),
            Entry(a, F, (), "", "δ of (4.7)", attr="delta", bound="> 0"))


def adaptive_parts() -> tuple[Part, ...]:
    """``adaptive_hinf`` (Sect. 4.2): the H∞ design and the update law (4.6)–(4.7)."""
    return (*game_hinf_parts(), Part((
        *_region("S", "3*n", "adaptation weight S of (4.6)"),
        Entry("problem/adaptation/parameter_names", S, ("3*n",), "",
              "what each entry of θ̂ estimates (offsets from the nominal robot)"))))


def neural_parts() -> tuple[Part, ...]:
    """``neural_hinf`` (Sect. 4.3): the H∞ design, the networks (4.8) and the law (4.10)."""
    net = "problem/network"
    return (*game_hinf_parts(), Part((
        Entry(f"{net}/weights", F, ("n", "h", "5*n"), "", "w_ij^k of (4.8), inputs "
              "x_e = [q̈^d; q̇^d; q^d; q̇; q]"),
        Entry(f"{net}/biases", F, ("n", "h"), "", "m_i^k of (4.8)"),
        Entry(net, F, (), "", "c of k(x_e) = c‖x̃‖ (4.12)", attr="vsc_gain", bound=">= 0"),
        *_region("Z", "n*h", "adaptation weight Z of (4.10)"))))


#: Plant stacks of each LPV kind with the book's names (Eqs. 3.29 and 3.34).
LPV_STACKS = {
    "lpv_sf": {"A": ("nx", "nx"), "B1": ("nx", "nw"), "B2": ("nx", "nu"), "C1": ("nz", "nx"),
               "C2": ("nu", "nx")},
    "lpv_of": {"A": ("nx", "nx"), "B1": ("nx", "nw"), "B2": ("nx", "nu"), "C1": ("nz", "nx"),
               "C2": ("ny", "nx"), "D11": ("nz", "nw"), "D12": ("nz", "nu"),
               "D21": ("ny", "nw")}}


def _basis(which: str, size: str, meaning: str) -> tuple[Entry, ...]:
    return (Entry(f"solution/{which}", S, (size,), "", meaning),
            Entry(f"solution/{which}_grad", S, (f"{size}*m",), "",
                  f"∂/∂ρ_j of each entry of {which}, row-major"),
            Entry("solution", I, (2,), "", f"[{size}, m], the shape of {which}_grad",
                  attr=f"{which}_grad_shape", bound="> 0"))


def lpv_parts(stacks: dict, equation: str) -> tuple[Part, ...]:
    """What ``lpv_sf`` and ``lpv_of`` (Sect. 3.4) share: the grid, the plant ``stacks`` of
    Eq. ``equation``, the options, the plant model (robot or explicit form), basis and X."""
    grid = Part((
        Entry("problem/rho", F, ("G", "m"), "rad or the parameter's unit", "the solve grid; "
              "its range per parameter is the certified box of ρ"),
        Entry("problem/rho_names", S, ("m",), "", "the parameter names expressions use"),
        Entry("problem/rate_bounds", F, ("m", 2), "per s", "[lower, upper] of each ρ̇: the "
              "certified box of ρ̇"),
        *(Entry(f"problem/{key}", F, ("G", *shape), "", f"{key} of Eq. "
                f"({equation}) at each grid point")
          for key, shape in stacks.items())))
    s = "problem/synthesis"
    options = Part((
        Entry(s, F, (), "", "γ_design / γ_opt", attr="backoff", bound="> 0"),
        Entry(s, F, (), "", "strictness margin of the LMIs", attr="margin", bound="> 0"),
        Entry(s, B, (), "", "constant Â_K, B̂_K, Ĉ_K, D_K (`lpv_of`)", attr="constant_hat"),
        Entry(s, F, (), "", "rebuild level above the LMIs' γ (`lpv_of`)",
              attr="reconstruction_slack", bound=">= 0"),
        Entry(s, I, (), "", "certificate grid refinement", attr="check_factor", bound="> 0"),
        Entry(s, S, (), "", "`auto` or `clarabel`", attr="solver"),
        Entry(s, S, (), "", "`refuse` or `clamp`: what the law does with ρ outside the box "
              "of /problem/rho (each parameter's grid range) or ρ̇ outside /problem/rate_bounds, "
              "the region the design is certified on", attr="outside_region")))
    q = Present("problem/quasi_lpv")
    robot_form = Part((
        Entry("problem/quasi_lpv/rho_states", I, ("m",), "", "indices into x̃ = [q̃; q̃̇] of "
              "the scheduled error states", bound=">= 0"),
        Entry("problem/quasi_lpv/reference", F, ("n",), "rad", "q^d at which A(q, q̇) of (3.4) "
              "is frozen"),
        Entry("problem/quasi_lpv/velocity", F, ("n",), "rad/s", "q̇ at which A is frozen")), q)
    e = Present("problem/plant_expressions")
    explicit = Part(tuple(
        entry for key in stacks for entry in (
            Entry(f"problem/plant_expressions/{key}", S, (None,), "",
                  f"entries of {key}, row-major, numbers or expressions of ρ"),
            Entry("problem/plant_expressions", I, (2,), "", f"[rows, cols] of {key}",
                  attr=f"{key}_shape", bound="> 0"))), e)
    solution = Part((
        Entry("solution", F, (), "", "design γ", attr="gamma", bound="> 0"),
        Entry("solution", F, (), "", "grid infimum of stage 1", attr="gamma_opt", bound="> 0"),
        Entry("solution", F, (), "", "back-off γ / γ_opt", attr="backoff", bound="> 0"),
        Entry("solution", F, (), "s", "control period", attr="dt", bound="> 0"),
        *_basis("basis", "M", "φ_i of X(ρ), Eq. (3.32)"),
        Entry("solution/X", F, ("M", "nx", "nx"), "", "X_i of Eq. (3.32), plant coordinates"),
        Entry("solution/state_scaling", F, ("nx",), "", "diagonal T (x = T x̃) of the balanced "
              "coordinates", bound="> 0"),
        Entry("solution/solver_status", S, (None,), "", "the status of every solve, in order "
              "(a record, not trusted)")))
    return grid, options, robot_part(q), robot_form, explicit, solution


#: ``lpv_of``: Y(ρ) and the balanced coordinates of the output-feedback controller (3.43).
LPV_OF_SOLUTION = Part((
    *_basis("basis_y", "My", "ψ_i of Y(ρ), Eq. (3.43)"),
    Entry("solution/Y", F, ("My", "nx", "nx"), "", "Y_i of Eq. (3.43)"),
    Entry("solution/input_scaling", F, ("nu",), "", "S_u of the balanced coordinates",
          bound="> 0"),
    Entry("solution/output_scaling", F, ("ny",), "", "S_y of the balanced coordinates",
          bound="> 0")))
#: ``lpv_of`` with ``constant_hat``: the book's constant controller variant (Sect. 3.5.3).
LPV_HAT = Part((
    Entry("solution/hat/A", F, ("nx", "nx"), "", "Â_K (balanced coordinates)"),
    Entry("solution/hat/B", F, ("nx", "ny"), "", "B̂_K"),
    Entry("solution/hat/C", F, ("nu", "nx"), "", "Ĉ_K"),
    Entry("solution/hat/D", F, ("nu", "ny"), "", "D_K")),
    AttrIs("problem/synthesis", "constant_hat", True))


def underactuated_parts(design: tuple[Entry, ...], solution: tuple[Entry, ...],
                        ragged: bool = False) -> tuple[Part, ...]:
    """What every per-phase underactuated kind (Chap. 5) stores: the nominal robot, the
    configuration and its P control phases (``runtime.underactuated``), the switching rule and
    set-point, then the kind's per-phase ``design`` and ``solution`` entries.  With ``ragged``
    the phases control different numbers of joints (at most nc): per-phase arrays hold each
    phase's block first and NaN after it."""
    ph, sc = "problem/phases", "problem/schedule"
    durations = Entry(f"{ph}/durations", F, ("P", "na"), "s", "duration of each controlled "
                      "joint's segment, in joint order of q_c", bound="> 0")
    if ragged:
        durations = Entry(f"{ph}/durations", F, ("P", "nc"), "s", "duration of each controlled "
                          "joint's segment, in joint order of q_c; NaN past the phase's n_c",
                          finite=False)
    return (robot_part(), Part((
        Entry(ph, S, (), "", "configuration, one letter A (active) or P (passive) per joint",
              attr="configuration"),
        Entry(f"{ph}/names", S, ("P",), "", "phase names (`APA_u`, `APA_l`, ...), in order"),
        Entry(f"{ph}/roles", I, ("P", "n"), "", "per phase and joint: 0 controlled (q_c), "
              "1 remaining (q_r), 2 locked by its brake", bound=">= 0"),
        durations,
        Entry(f"{sc}/setpoint", F, ("n",), "rad", "the set-point every joint is brought to"),
        Entry(f"{sc}/start", F, ("n",), "rad", "nominal start of the first phase (the "
              "design-time coupling check)"),
        Entry(sc, F, (), "rad", "a free passive joint this close to its set-point ...",
              attr="position_tolerance", bound="> 0"),
        Entry(sc, F, (), "rad/s", "... and this slow is locked; the next phase starts",
              attr="speed_tolerance", bound="> 0"),
        Entry("solution", F, (), "s", "control period", attr="dt", bound="> 0"),
        *design, *solution)),)


_NOMINAL = Present("problem/nominal")
#: The optional fully actuated stage of an underactuated kind (Sect. 6.2's recovery,
#: ``synth.problems.underactuated_nominal``): the Chapter 2 design run until the fault is detected.
NOMINAL = Part((
    Entry("problem/nominal", S, (), "", "the configuration it runs in (every joint `A`)",
          attr="configuration"),
    Entry("problem/nominal/Kp", F, ("n", "n"), "1/s²", "PD gain of the inner loop (2.4)"),
    Entry("problem/nominal/Kd", F, ("n", "n"), "1/s", "PD gain of the inner loop (2.4)"),
    Entry("problem/nominal/We", F, (3,), "", "weight (2.10) as (a, c, d) of W(s) = d + c/(s − a)"),
    Entry("problem/nominal/Wdelta", F, (3,), "", "weight (2.11), as We"),
    Entry("problem/nominal", F, (), "", "s_y: the outer loop reads y = s_y (q^d − q)",
          attr="output_scale", bound="> 0"),
    Entry("problem/nominal", S, (), "", "how We, Wdelta are laid out", attr="weight_layout"),
    Entry("problem/nominal", F, (), "", "γ search: lower end", attr="gamma_min", bound=">= 0"),
    Entry("problem/nominal", F, (), "", "γ search: upper end", attr="gamma_max", bound="> 0"),
    Entry("problem/nominal", F, (), "", "γ search: relative tolerance", attr="gamma_rtol",
          bound="> 0"),
    Entry("solution/nominal", F, (), "", "achieved closed-loop ‖T_zw‖∞", attr="gamma", bound="> 0"),
    Entry("solution/nominal", F, (), "", "the γ the controller was built for",
          attr="gamma_bound", bound="> 0"),
    Entry("solution/nominal/K/A", F, ("nk", "nk"), "", "continuous outer-loop controller, u = K y"),
    Entry("solution/nominal/K/B", F, ("nk", "n"), "", "input matrix, from y"),
    Entry("solution/nominal/K/C", F, ("n", "nk"), "", "output matrix, to u"),
    Entry("solution/nominal/K/D", F, ("n", "n"), "", "feedthrough"),
    Entry("solution/nominal/Kd/A", F, ("nk", "nk"), "", "discrete realization the runtime runs"),
    Entry("solution/nominal/Kd/B", F, ("nk", "n"), "", "input matrix, from y"),
    Entry("solution/nominal/Kd/C", F, ("n", "nk"), "", "output matrix, to u"),
    Entry("solution/nominal/Kd/D", F, ("n", "n"), "", "feedthrough"),
    Entry("solution/nominal/Kd", F, (), "s", "control period (the phases' `dt`)", attr="dt",
          bound="> 0"),
    Entry("solution/nominal/Kd", S, (), "", "discretization (`zoh`)", attr="method")), _NOMINAL)


def underactuated_game_parts() -> tuple[Part, ...]:
    """``underactuated_game`` (Sect. 5.4): the H∞ game design of Sect. 3.3.1 per phase."""
    w = "problem/weights"
    return underactuated_parts((
        Entry(f"{w}/Q1", F, ("P", "na", "na"), "", "factor Q1 of Q (3.17), per phase"),
        Entry(f"{w}/Q2", F, ("P", "na", "na"), "", "factor Q2 of Q (3.17), per phase"),
        Entry(f"{w}/Q12", F, ("P", "na", "na"), "", "cross block Q12 of Q (3.17), per phase"),
        Entry(f"{w}/R", F, ("P", "na", "na"), "", "control weight R as the spec gave it")), (
        Entry("solution/gamma", F, ("P",), "", "γ of each phase's design", bound="> 0"),
        Entry("solution/T0", F, ("P", "2*na", "2*na"), "", "[[I, 0], [T11, T12]] of (5.13)"),
        Entry("solution/R", F, ("P", "na", "na"), "", "R of ū* = −R⁻¹B̄ᵀT0x̃_c (5.19)"),
        Entry("solution/K", F, ("P", "na", "na"), "", "K_c of P_c (Sect. 5.4)")))
def _padded(path: str, shape: tuple, meaning: str) -> Entry:
    """A per-phase array of a ragged underactuated kind: the phase's block, then NaN."""
    return Entry(path, F, shape, "", meaning + "; NaN past the phase's n_c", finite=False)


def _phase_games() -> tuple[tuple[Entry, ...], tuple[Entry, ...]]:
    """Per-phase game designs of Sect. 3.3.1 on n_c controlled joints, NaN-padded to nc."""
    w = "problem/weights"
    return ((
        _padded(f"{w}/Q1", ("P", "nc", "nc"), "factor Q1 of Q (3.17), per phase"),
        _padded(f"{w}/Q2", ("P", "nc", "nc"), "factor Q2 of Q (3.17), per phase"),
        _padded(f"{w}/Q12", ("P", "nc", "nc"), "cross block Q12 of Q (3.17), per phase"),
        _padded(f"{w}/R", ("P", "nc", "nc"), "control weight R as the spec gave it")), (
        Entry("solution/gamma", F, ("P",), "", "γ of each phase's design", bound="> 0"),
        _padded("solution/T0", ("P", "2*nc", "2*nc"), "[[I, 0], [T11, T12]] of (5.13)"),
        _padded("solution/R", ("P", "nc", "nc"), "R of the phase's law (5.23)"),
        _padded("solution/K", ("P", "nc", "nc"), "K_c of P_c (Sect. 5.5.1)")))


def _phase_region(a: str) -> tuple[Entry, ...]:
    return (Entry(a, F, (), "", "region θ̂ᵀθ̂ ≤ M_θ + δ of (4.7)", attr="M_theta", bound="> 0"),
            Entry(a, F, (), "", "δ of (4.7)", attr="delta", bound="> 0"),
            Entry(a, B, (), "", "whether each phase starts from the estimate the previous one "
                  "ended with (Sect. 5.6.4)", attr="handoff"))


def underactuated_adaptive_parts() -> tuple[Part, ...]:
    """``underactuated_adaptive`` (Sect. 5.5.1): per phase a game design on its n_c controlled
    joints; one estimate θ̂ of the 3n arm parameters shared by the phases."""
    design, solution = _phase_games()
    a = "problem/adaptation"
    return underactuated_parts((*design,
        Entry(f"{a}/S", F, ("3*n", "3*n"), "", "adaptation weight S̄ = S of (5.23)"),
        Entry(f"{a}/theta0", F, ("3*n",), "", "θ̄(0), offsets from the nominal parameters"),
        Entry(f"{a}/parameter_names", S, ("3*n",), "", "what each entry of θ̂ estimates"),
        *_phase_region(a)), solution, ragged=True)


def underactuated_neural_parts() -> tuple[Part, ...]:
    """``underactuated_neural`` (Sect. 5.5.2): per phase a game design and one network of
    (4.8) per controlled joint (Ξ of 5.29), with the book's hidden layers."""
    design, solution = _phase_games()
    a, net = "problem/adaptation", "problem/network"
    return underactuated_parts((*design,
        Entry(net, I, (), "", "hidden neurons h of every network", attr="neurons", bound="> 0"),
        Entry(net, F, (), "", "biases evenly spaced on ±bias_limit (Sect. 4.4.3)",
              attr="bias_limit", bound=">= 0"),
        Entry(net, F, (), "", "c of k(x_e) = c‖x̃_c‖ (4.12)", attr="vsc_gain", bound=">= 0"),
        Entry(a, F, (), "", "Z = z I of (4.10)", attr="Z", bound="> 0"),
        Entry(a, F, (), "", "initial value of every output weight", attr="theta0"),
        *_phase_region(a)), solution, ragged=True)


def mjls_parts(*, disturbance: bool, polytope: bool) -> tuple[Part, ...]:
    """The explicit Markov jump model of Eq. (6.9) and the weights of (6.10) (Sect. 6.4),
    with the disturbance input W where the kind has one, the transition matrix P or its
    polytope, and the state-feedback gains u(k) = F_θ(k) x(k).  N Markov states, n states,
    m inputs, r disturbances, M polytope vertices."""
    model = Part((
        Entry("problem/A", F, ("N", "n", "n"), "", "A_i of (6.9), one per Markov state"),
        Entry("problem/B", F, ("N", "n", "m"), "", "B_i of (6.9)"),
        Entry("problem/Q", F, ("N", "n", "n"), "", "Q_i = C_iᵀC_i of (6.10)"),
        Entry("problem/R", F, ("N", "m", "m"), "", "R_i = D_iᵀD_i of (6.10)"),
        Entry("problem/L", F, ("N", "n", "m"), "", "cross weight L_i = C_iᵀD_i of (6.10)"),
        Entry("problem/states", S, ("N",), "", "name of each Markov state (`mode 0`, … for "
              "an explicit model)")) + (
        (Entry("problem/W", F, ("N", "n", "r"), "", "disturbance input W_i of (6.9)"),)
        if disturbance else ()) + (
        (Entry("problem/P_vertices", F, ("M", "N", "N"), "", "vertices P^k of the polytope of "
               "transition matrices (Sect. 6.4.3)", bound=">= 0"),) if polytope else
        (Entry("problem/P", F, ("N", "N"), "", "transition probabilities p_ij = "
               "Pr(θ(k+1) = j | θ(k) = i)", bound=">= 0"),)))
    gains = Part((
        Entry("solution/F", F, ("N", "m", "n"), "", "u(k) = F_i x(k) in Markov state i"),
        Entry("solution/X", F, ("N", "n", "n"), "", "X_i of the coupled equations (Riccati: "
              "the cost-to-go x'X_i x; mixed: the LMI variable)"),
        Entry("solution", F, (), "s", "period of the discrete model, the law's dt", attr="dt",
              bound="> 0")))
    return model, gains


def mjls_robot_part() -> Part:
    """/problem/robot_model: the robot form of the Markov model (Sect. 6.3), read by the robot
    Markov law (``runtime.laws.markov_robot``).  ``joints`` joints, ``blocks`` control phases
    (the all-passive configuration is one block), ``points`` linearization points, ``C`` the
    configurations of the fault sequence."""
    g = "problem/robot_model"
    robot = tuple(Entry(f"{g}/robot/{name}", F, ("joints",), unit, meaning) for name, unit, meaning in (
        ("masses", "kg", "link masses"), ("lengths", "m", "link lengths"),
        ("coms", "m", "distance of each link's centre of mass from its joint"),
        ("inertias", "kg m²", "link inertias about the centre of mass"),
        ("viscous_friction", "N m s/rad", "viscous friction coefficients"))) + (
        Entry(f"{g}/robot", S, (), "", "`planar_arm`", attr="model"),
        Entry(f"{g}/robot", F, (), "m/s²", "gravity", attr="gravity"),
        Entry(f"{g}/robot", F, (), "kg", "payload at the tip", attr="payload"))
    return Part(robot + (
        Entry(f"{g}/points", F, ("points", "joints"), "rad", "linearization points (Table 6.3 order)"),
        Entry(f"{g}/configurations", S, ("C",), "", "configurations of the fault sequence (or all)"),
        Entry(f"{g}/block_names", S, ("blocks",), "", "control phase of each block (`APA_u`, …)"),
        Entry(f"{g}/block_configurations", S, ("blocks",), "", "configuration of each block"),
        Entry(f"{g}/block_roles", I, ("blocks", "joints"), "", "per joint 0 controlled, 1 "
              "remaining, 2 locked (all 2 for the all-passive block)"),
        Entry(f"{g}/K_P", F, ("blocks", "joints", "joints"), "N m/rad", "PD pre-compensation "
              "K_P of (6.4), joint-indexed (torque row, controlled-joint column)"),
        Entry(f"{g}/K_D", F, ("blocks", "joints", "joints"), "N m s/rad", "K_D of (6.4), joint-indexed"),
        Entry(f"{g}/state_block", I, ("N",), "", "block of each Markov state"),
        Entry(f"{g}/state_point", I, ("N",), "", "linearization point of each Markov state (-1: none)"),
        Entry(f"{g}/setpoint", F, ("joints",), "rad", "where a phase's free passive joints settle"),
        Entry(g, S, (), "", "`identity` or `zero`: the padding of the uncontrolled joints", attr="padding"),
        Entry(g, F, (), "rad", "phase change: passive joints within this of the set-point",
              attr="position_tolerance", bound="> 0"),
        Entry(g, F, (), "rad/s", "phase change: and slower than this", attr="speed_tolerance",
              bound="> 0")), Present(g))


def mjls_detector_part() -> Part:
    """/problem/robot_model/detector: the filtered torque prediction error detector of
    Sect. 6.6.2 (``runtime.detectors_torque``) the robot Markov law runs behind."""
    g = "problem/robot_model/detector"
    return Part((
        Entry(f"{g}/thresholds", F, ("joints",), "N m", "gamma_2 per joint", bound="> 0"),
        Entry(g, F, (), "", "filter gain eta", attr="eta", bound="> 0"),
        Entry(g, F, (), "1/s", "filter pole lambda", attr="lambda", bound="> 0"),
        Entry(g, F, (), "s", "detector period (divides the model's dt)", attr="dt", bound="> 0")),
        Present(g))


#: ``mjls_h2``, ``mjls_hinf``: the stopping rule of the coupled Riccati iteration.
MJLS_ITERATION = Part((
    Entry("problem", F, (), "", "relative residual at which the iteration stops", attr="tol",
          bound="> 0"),
    Entry("problem", I, (), "", "iteration cap", attr="max_iter", bound="> 0"),
    Entry("solution", I, (), "", "iterations the solution took", attr="iterations",
          bound="> 0")))
#: ``mjls_hinf``: the γ search and the worst-case disturbance of conditions 1–3 (Sect. 6.4.2).
MJLS_HINF = Part((
    Entry("problem", F, (), "", "γ search: lower end", attr="gamma_min", bound=">= 0"),
    Entry("problem", F, (), "", "γ search: upper end", attr="gamma_max", bound="> 0"),
    Entry("problem", F, (), "", "γ search: relative tolerance", attr="gamma_rtol", bound="> 0"),
    Entry("solution", F, (), "", "the γ of conditions 1–3 (the attenuation guaranteed)",
          attr="gamma", bound="> 0"),
    Entry("solution/K_w", F, ("N", "r", "n"), "", "worst-case disturbance w = K_w,i x (the "
          "book's G_i/γ)")))
#: ``mjls_hinf``: how the game equations were solved and the γ search's record (issue 10;
#: absent from artifacts built before it).
MJLS_HINF_SEARCH = Part((
    Entry("problem", S, (), "", "`recursive` or `value` (`synthesis.riccati_method`)",
          attr="riccati_method"),
    Entry("solution/gamma_search", S, (), "", "the iteration that ran: `recursive/direct`, "
          "`recursive/iterative` (the coupled Lyapunov solve of the recursion) or `value`",
          attr="method"),
    Entry("solution/gamma_search/gamma", F, ("G",), "", "every γ tried, in order", bound="> 0"),
    Entry("solution/gamma_search/feasible", B, ("G",), "", "whether conditions 1–3 held there"),
    Entry("solution/gamma_search/iterations", I, ("G",), "", "the steps the iteration took "
          "there (value steps plus recursion steps)", bound=">= 0")),
    Present("solution/gamma_search"))
#: ``mjls_mixed``: the LMIs of Sect. 6.4.3 and their variables (F_i = Y_i Q_i⁻¹).
MJLS_MIXED = Part((
    Entry("problem", F, (), "", "the H∞ level γ imposed", attr="gamma", bound="> 0"),
    Entry("problem", F, (), "", "strictness margin of the LMIs", attr="margin", bound="> 0"),
    Entry("problem", S, (), "", "`auto` or `clarabel`", attr="solver"),
    Entry("solution", F, (), "", "the γ imposed", attr="gamma", bound="> 0"),
    Entry("solution", F, (), "", "ζ: the LMIs' bound on Σ_i tr(W_iᵀ X_i W_i)", attr="zeta",
          bound=">= 0"),
    Entry("solution/S", F, ("N", "n", "n"), "", "the book's Q_i (X_i ≥ Q_i⁻¹)"),
    Entry("solution/Y", F, ("N", "m", "n"), "", "Y_i, F_i = Y_i Q_i⁻¹"),
    Entry("solution/solver_status", S, (None,), "", "the status of every solve (a record, "
          "not trusted)")))
def closed_chain_part(arms: int = 2) -> Part:
    """/problem/robot: a closed chain of ``arms`` planar arms holding a load
    (``runtime.robots.closed_chain``)."""
    g = "problem/robot"
    arm_entries = tuple(
        entry for i in range(1, arms + 1) for entry in (
            Entry(f"{g}/arm{i}/masses", F, ("n_arm",), "kg", f"arm {i}: link masses"),
            Entry(f"{g}/arm{i}/lengths", F, ("n_arm",), "m", f"arm {i}: link lengths"),
            Entry(f"{g}/arm{i}/coms", F, ("n_arm",), "m", f"arm {i}: centre-of-mass distances"),
            Entry(f"{g}/arm{i}/inertias", F, ("n_arm",), "kg m²", f"arm {i}: link inertias"),
            Entry(f"{g}/arm{i}/viscous_friction", F, ("n_arm",), "N m s/rad",
                  f"arm {i}: viscous friction"),
            Entry(f"{g}/arm{i}", S, (), "", "`planar_arm`", attr="model"),
            Entry(f"{g}/arm{i}", F, (), "m/s²", "gravity", attr="gravity"),
            Entry(f"{g}/arm{i}", F, (), "kg", "payload at the tip (0)", attr="payload")))
    return Part((
        Entry(g, S, (), "", "`closed_chain`", attr="model"),
        Entry(g, I, (), "", "number of arms m", attr="arms", bound="> 0", defines="arms"),
        Entry(f"{g}/bases", F, ("arms", 3), "m, m, rad", "base pose [x, y, turn] of each arm"),
        Entry(f"{g}/grasps", F, ("arms", 3), "m, m, rad", "grasp point in the load frame and "
              "turn of the end effector from the load"),
        Entry(g, F, (), "kg", "load mass m_o (the DLCC uses only I_o / m_o)", attr="load_mass",
              bound="> 0"),
        Entry(g, F, (), "kg m²", "load inertia I_o", attr="load_inertia", bound="> 0"),
        Entry(g, F, (), "1/s", "Baumgarte damping α", attr="baumgarte_alpha", bound=">= 0"),
        Entry(g, F, (), "1/s", "Baumgarte stiffness β", attr="baumgarte_beta", bound=">= 0"),
        *arm_entries))


#: ``dlcc``: the load-carrying capacity of Sect. 7.4 per case and sample.
DLCC = (closed_chain_part(), Part((
    Entry("problem", F, (), "N m", "τ_max of every active joint (7.46)", attr="torque_limit",
          bound="> 0"),
    Entry("problem", I, (), "", "samples per case", attr="samples", bound="> 0"),
    Entry("problem/elbows", I, ("arms",), "", "elbow branch (sign of q2) of each arm"),
    Entry("problem/path_start", F, (3,), "m, m, rad", "load pose at t = 0"),
    Entry("problem/path_end", F, (3,), "m, m, rad", "load pose at the end of each case"),
    Entry("problem/case_names", S, ("C",), "", "the cases"),
    Entry("problem/passive", B, ("C", "n"), "", "passive joints of each case, q = [q_A; q_B]"),
    Entry("problem/durations", F, ("C",), "s", "duration of the quintic path", bound="> 0"),
    Entry("solution/capacity", F, ("C", "N"), "kg", "m_o* of each sample (inf: unbounded, "
          "NaN: no optimum)", finite=False),
    Entry("solution/status", I, ("C", "N"), "", "0 optimal, 2 infeasible, 3 unbounded, "
          "4 failed"),
    Entry("solution/torques", F, ("C", "N", "n"), "N m", "τ* of each optimal sample (NaN "
          "otherwise)", finite=False),
    Entry("solution/dlcc", F, ("C",), "kg", "DLCC of each case: min over its samples, 0 if "
          "any is infeasible", finite=False))))


#: ``mjls_of``: the continuous MJLS (6.12) with the rate matrix Λ (6.11), the LMI variables
#: of Sect. 6.5, the controller (Ac, Bc, Cc) and its zero-order hold.  N Markov states, n
#: plant (and controller) states, nu controls, nw disturbances, nz controlled and ny
#: measured outputs.
MJLS_OF = Part((
    Entry("problem/A", F, ("N", "n", "n"), "", "A_i of (6.12), one per Markov state"),
    Entry("problem/B", F, ("N", "n", "nu"), "", "control input B_i of (6.12)"),
    Entry("problem/W", F, ("N", "n", "nw"), "", "disturbance input W_i of (6.12)"),
    Entry("problem/C1", F, ("N", "nz", "n"), "", "z = C1_i x + D1_i u"),
    Entry("problem/D1", F, ("N", "nz", "nu"), "", "z = C1_i x + D1_i u"),
    Entry("problem/C2", F, ("N", "ny", "n"), "", "y = C2_i x + D2_i w"),
    Entry("problem/D2", F, ("N", "ny", "nw"), "", "y = C2_i x + D2_i w"),
    Entry("problem/Lambda", F, ("N", "N"), "1/s", "transition rates λ_ij (6.11), rows "
          "summing to 0"),
    Entry("problem/states", S, ("N",), "", "name of each Markov state"),
    Entry("problem", F, (), "", "stage 2 keeps γ ≤ backoff · γ_opt", attr="backoff",
          bound="> 0"),
    Entry("problem", F, (), "", "strictness margin of the LMIs", attr="margin", bound="> 0"),
    Entry("problem", S, (), "", "`auto` or `clarabel`", attr="solver"),
    Entry("solution/X", F, ("N", "n", "n"), "", "X_i of the LMIs of Sect. 6.5"),
    Entry("solution/Y", F, ("N", "n", "n"), "", "Y_i of the LMIs"),
    Entry("solution/L", F, ("N", "n", "ny"), "", "L_i of the LMIs"),
    Entry("solution/F", F, ("N", "nu", "n"), "", "F_i of the LMIs"),
    Entry("solution/Ac", F, ("N", "n", "n"), "", "controller v' = Ac_i v + Bc_i y"),
    Entry("solution/Bc", F, ("N", "n", "ny"), "", "controller input matrix"),
    Entry("solution/Cc", F, ("N", "nu", "n"), "", "u = Cc_i v"),
    Entry("solution/solver_status", S, (None,), "", "the status of every solve (a record, "
          "not trusted)"),
    Entry("solution", F, (), "", "the γ the controller was built for (its guaranteed bound)",
          attr="gamma", bound="> 0"),
    Entry("solution", F, (), "", "the LMIs' level at the design point", attr="gamma_lmi",
          bound="> 0"),
    Entry("solution", F, (), "", "the smallest γ of the LMIs (stage 1)", attr="gamma_opt",
          bound="> 0"),
    Entry("solution/Kd/A", F, ("N", "n", "n"), "", "zero-order hold of Ac_i, the runtime's "
          "v(k+1) = A_i v(k) + B_i y(k)"),
    Entry("solution/Kd/B", F, ("N", "n", "ny"), "", "zero-order hold of Bc_i"),
    Entry("solution/Kd/C", F, ("N", "nu", "n"), "", "u(k) = C_i v(k)"),
    Entry("solution/Kd", F, (), "s", "control period", attr="dt", bound="> 0"),
    Entry("solution/Kd", S, (), "", "discretization (`zoh`)", attr="method")))
#: ``mjls_of``: the units the LMIs were solved in (``synth.solvers.mjls_of.Balance``):
#: x = T x̄, u = D_u ū, y = D_y ȳ, z̄ = z/s; X, Y, L, F are the balanced problem's variables.
#: Absent: the model's own units.
MJLS_OF_BALANCE = Part((
    Entry("solution/balance/state", F, ("n",), "", "diagonal of T (powers of 2)", bound="> 0"),
    Entry("solution/balance/input", F, ("nu",), "", "diagonal of D_u", bound="> 0"),
    Entry("solution/balance/output", F, ("ny",), "", "diagonal of D_y", bound="> 0"),
    Entry("solution/balance", F, (), "", "scale s of z (γ = s γ̄)", attr="z", bound="> 0")),
    Present("solution/balance"))
#: ``cooperative_hybrid``: the hybrid motion/squeeze control of Sect. 7.3 (ks = 3 (arms − 1)).
COOPERATIVE_HYBRID = (closed_chain_part(), Part((
    Entry("problem/elbows", I, ("arms",), "", "elbow branch (sign of q2) of each arm"),
    Entry("problem/passive", B, ("n",), "", "passive joints, q = [q_A; q_B] (no torque)"),
    Entry("problem/Kp", F, (3,), "N/m, N/m, N m/rad", "diagonal of K_p (7.19)", bound="> 0"),
    Entry("problem/Kv", F, (3,), "N s/m, N s/m, N m s/rad", "diagonal of K_v (7.19)",
          bound="> 0"),
    Entry("problem/squeeze_setpoint", F, ("ks",), "N, N, N m", "Γ_sd of the controlled "
          "squeeze components (7.39), 0 at free ones"),
    Entry("problem/Ki", F, ("ks",), "1/s", "diagonal of K_i (7.39)", bound=">= 0"),
    Entry("problem/squeeze_free", B, ("ks",), "", "squeeze components solved from the passive "
          "joints' constraints (7.37)"),
    Entry("problem/path_start", F, (3,), "m, m, rad", "load pose at t = 0"),
    Entry("problem/path_end", F, (3,), "m, m, rad", "load pose at the end of the path"),
    Entry("problem", F, (), "s", "duration of the quintic load path", attr="path_duration",
          bound="> 0"),
    Entry("problem", F, (), "s", "control period, also the squeeze integral's step",
          attr="dt", bound="> 0"),
    Entry("solution/times", F, ("N",), "s", "path samples of the assumption checks"),
    Entry("solution/rank_ratio", F, ("N",), "", "σ_min/σ_max of R_p (Assumption 2; NaN "
          "without passive joints)", finite=False),
    Entry("solution/squeeze_ratio", F, ("N",), "", "σ_min/σ_max of the free components' "
          "block of (7.37) (NaN without passive joints)", finite=False))))


#: What ``cooperative_game`` and ``cooperative_lpv`` (Sects. 9.4–9.5) share: the closed chain,
#: actuation, squeeze control (9.14)–(9.17) and load path (ks = 3 (arms − 1)).
COOPERATIVE_REDUCED = (closed_chain_part(), Part((
    Entry("problem/elbows", I, ("arms",), "", "elbow branch (sign of q2) of each arm"),
    Entry("problem/passive", B, ("n",), "", "passive joints, q = [q_A; q_B] (no torque)"),
    Entry("problem/squeeze_setpoint", F, ("ks",), "N, N, N m", "Γ_sc^d of the controlled "
          "squeeze components (9.14)/(9.16), 0 at free ones"),
    Entry("problem/Ki", F, ("ks",), "1/s", "diagonal of K_i (9.14)/(9.16)", bound=">= 0"),
    Entry("problem/squeeze_free", B, ("ks",), "", "squeeze components solved from the passive "
          "joints' constraints (9.15)"),
    Entry("problem/path_start", F, (3,), "m, m, rad", "load pose at t = 0"),
    Entry("problem/path_end", F, (3,), "m, m, rad", "load pose at the end of the path"),
    Entry("problem", F, (), "s", "duration of the quintic load path", attr="path_duration",
          bound="> 0"),
    Entry("problem", F, (), "s", "control period, also the squeeze integral's step",
          attr="dt", bound="> 0"))))


#: The arc of circle of the load path of Sect. 9.8 (required by ``cooperative_neural``,
#: optional for ``cooperative_game`` and ``cooperative_lpv``, whose path is otherwise the line).
COOPERATIVE_ARC = (
    Entry("problem/arc_center", F, (2,), "m", "center of the arc of the load path (Sect. 9.8)"),
    Entry("problem", F, (), "m", "radius of the arc", attr="arc_radius", bound="> 0"))
_ARC = Part(COOPERATIVE_ARC, AnyStored(COOPERATIVE_ARC))


def cooperative_game_parts() -> tuple[Part, ...]:
    """``cooperative_game`` (Sect. 9.5.2): the H∞ game design of Sect. 3.3.1 for the three
    load coordinates, applied by (9.23)."""
    w = "problem/weights"
    return (*COOPERATIVE_REDUCED, Part((
        Entry(f"{w}/Q1", F, (3, 3), "", "factor Q1 of Q (3.17)"),
        Entry(f"{w}/Q2", F, (3, 3), "", "factor Q2 of Q (3.17)"),
        Entry(f"{w}/Q12", F, (3, 3), "", "cross block Q12 of Q (3.17)"),
        Entry(f"{w}/R", F, (3, 3), "", "control weight R as the spec gave it"),
        Entry(w, S, (), "", "`given`, `min` or `h2_limit`", attr="gamma_choice"),
        Entry("solution", F, (), "", "attenuation level γ (inf for the H2 limit)", attr="gamma",
              finite=False, bound="> 0"),
        Entry("solution", S, (), "", "how γ was obtained", attr="gamma_source"),
        Entry("solution/T0", F, (6, 6), "", "[[I, 0], [T11, T12]] of (9.21), Eq. (3.15)"),
        Entry("solution/R", F, (3, 3), "", "R of u = −R⁻¹BᵀT0x̃ (3.14)"),
        Entry("solution/K", F, (3, 3), "", "K of (3.15): P of (3.12)"))), _ARC,
        Part((Entry(w, F, (), "", "relative margin of γ above sqrt(λmax(R))",
                    attr="gamma_margin", bound="> 0"),), AttrIs(w, "gamma_choice", "min")))


def cooperative_neural_parts() -> tuple[Part, ...]:
    """``cooperative_neural`` (Sect. 9.6): the gains of (9.25)–(9.34) for 9 networks of p
    neurons (all input weights 1, Sect. 9.8) on the arc path of Sect. 9.8."""
    w = "problem/network"
    return (*COOPERATIVE_REDUCED, Part((
        *COOPERATIVE_ARC,
        Entry(f"{w}/Lambda_o", F, (3,), "1/s", "diagonal of Λ_o (9.26)", bound="> 0"),
        Entry(f"{w}/Lambda_f", F, ("n",), "", "diagonal of Λ_f of the filter (9.25)", bound="> 0"),
        Entry(f"{w}/K", F, (9,), "", "diagonal of K = diag[K_0, K_1, K_2] (9.34)", bound="> 0"),
        Entry(f"{w}/biases", F, ("p",), "", "biases m_i of every network (9.28)"),
        Entry(f"{w}/theta0", F, ("9*p",), "", "Θ(0), inside ΘᵀΘ ≤ M"),
        Entry(w, F, (), "1/s", "η of (9.25)", attr="eta", bound="> 0"),
        Entry(w, F, (), "", "ρ of (9.34)", attr="rho", bound="> 0"),
        Entry(w, F, (), "", "S of the update law (9.33), S I", attr="S", bound="> 0"),
        Entry(w, F, (), "", "M of the projection", attr="M_theta", bound="> 0"),
        Entry(w, F, (), "", "δ of the projection", attr="delta", bound="> 0"),
        Entry(w, F, (), "", "c of k(x_e) = c ‖[e_o; ė_o]‖", attr="vsc_gain", bound=">= 0"),
        Entry("solution", F, (), "", "certified attenuation level γ", attr="gamma", bound="> 0"),
        Entry("solution", F, (), "", "γ_min = 1/(2 sqrt(min K))", attr="gamma_min", bound="> 0"),
        Entry("solution/P", F, (9,), "", "diagonal of P = K − I/(4γ²) (theorem item 2)",
              bound="> 0"))),
        Part((Entry(f"{w}/boundary_layer", F, (), "m/s, rad/s", "width φ of sat(s/φ) replacing "
                    "sgn(s) in (9.34), a departure from the book (absent: sgn)", attr="width",
                    bound="> 0"),), Present(f"{w}/boundary_layer")))


def cooperative_lpv_parts() -> tuple[Part, ...]:
    """``cooperative_lpv`` (Sect. 9.5.1): the gridded quasi-LPV design of (9.20) scheduled on
    the load position error (m = 3 parameters, G grid points, M basis functions)."""
    s = "problem/synthesis"
    return (*COOPERATIVE_REDUCED, Part((
        Entry("problem/rho", F, ("G", 3), "m, m, rad", "the solve grid of ρ = x̃_o; its range "
              "per parameter is the certified box the law clamps ρ onto"),
        Entry("problem/rho_names", S, (3,), "", "`ex`, `ey`, `ephi`"),
        Entry("problem/rate_bounds", F, (3, 2), "m/s, m/s, rad/s", "[lower, upper] of each ρ̇"),
        Entry("problem/lmi/reference", F, (3,), "m, m, rad", "load pose at ρ = 0 where M̄ is "
              "frozen (x_o = reference + ρ)"),
        Entry("problem/lmi/velocity", F, (3,), "m/s, m/s, rad/s", "load velocity at which C̄ "
              "is frozen"),
        Entry("problem/lmi/A", F, ("G", 6, 6), "", "A(ρ) of (9.20) at each grid point"),
        Entry(s, F, (), "", "γ_design / γ_opt", attr="backoff", bound="> 0"),
        Entry(s, F, (), "", "strictness margin of the LMIs", attr="margin", bound="> 0"),
        Entry(s, I, (), "", "certificate grid refinement", attr="check_factor", bound="> 0"),
        Entry(s, S, (), "", "`auto` or `clarabel`", attr="solver"),
        Entry("solution", F, (), "", "design γ", attr="gamma", bound="> 0"),
        Entry("solution", F, (), "", "grid infimum of stage 1", attr="gamma_opt", bound="> 0"),
        Entry("solution", F, (), "", "back-off γ / γ_opt", attr="backoff", bound="> 0"),
        *_basis("basis", "M", "φ_i of X(ρ), Eq. (3.32)"),
        Entry("solution/X", F, ("M", 6, 6), "", "X_i of Eq. (3.32), plant coordinates"),
        Entry("solution/state_scaling", F, (6,), "", "diagonal T (x = T x̃) of the balanced "
              "coordinates", bound="> 0"))), _ARC)


def fdi_part(arms: int = 2) -> Part:
    """``fdi_cooperative``'s detection and training settings and its trained networks
    (Sect. 8.4, ``runtime.laws.fdi``): ni = 3 n_arm + 3 inputs and h hidden units of each
    arm's MLP, C RBF centres, nc = 2 n + 1 classes, S design states, R training paths, F
    faulty training (path, time) pairs, H held-out paths, V and Vr validation patterns of an
    MLP and of the RBF."""
    g, p = "solution/fdi", "problem/fdi"
    mlp = tuple(entry for i in range(1, arms + 1) for entry in (
        Entry(f"{g}/mlp{i}/x_mean", F, ("ni",), "", f"arm {i} MLP (8.11): input mean [q, q̇, τ, h]"),
        Entry(f"{g}/mlp{i}/x_scale", F, ("ni",), "", f"arm {i} MLP: input scale", bound="> 0"),
        Entry(f"{g}/mlp{i}/W1", F, ("ni", "h"), "", f"arm {i} MLP: hidden weights (tanh)"),
        Entry(f"{g}/mlp{i}/b1", F, ("h",), "", f"arm {i} MLP: hidden biases"),
        Entry(f"{g}/mlp{i}/W2", F, ("h", "n_arm"), "", f"arm {i} MLP: output weights"),
        Entry(f"{g}/mlp{i}/b2", F, ("n_arm",), "", f"arm {i} MLP: output biases"),
        Entry(f"{g}/mlp{i}/y_mean", F, ("n_arm",), "rad/s", f"arm {i} MLP: output mean (Δq̇)"),
        Entry(f"{g}/mlp{i}/y_scale", F, ("n_arm",), "rad/s", f"arm {i} MLP: output scale",
              bound="> 0"),
        Entry(f"{g}/mlp{i}/validation_x", F, ("V", "ni"), "", f"arm {i}: held-out inputs"),
        Entry(f"{g}/mlp{i}/validation_y", F, ("V", "n_arm"), "rad/s", f"arm {i}: held-out Δq̇"),
        Entry(f"{g}/mlp{i}", I, (), "", f"arm {i}: training patterns", attr="train_size",
              bound="> 0"),
        Entry(f"{g}/mlp{i}", F, (), "rad/s", f"arm {i}: RMS validation error of Δq̇",
              attr="validation_error", bound=">= 0")))
    return Part((
        Entry(p, F, (), "rad, rad/s", "measurement noise σ of every q and q̇", attr="noise_std",
              bound="> 0"),
        Entry(p, F, (), "", "per-sample false-alarm rate α of the detection tests",
              attr="false_alarm", bound="> 0"),
        Entry(p, F, (), "", "per-sample missed-isolation rate β", attr="missed_isolation",
              bound="> 0"),
        Entry(p, F, (), "rad/s", "δ of the low-velocity flags ζ", attr="delta", bound="> 0"),
        Entry(p, I, (), "", "d: consecutive samples of one class to declare a fault",
              attr="d", bound="> 0"),
        Entry(f"{p}/training_paths", F, ("R", 5), "m, m, rad, s, kg", "fault-free training "
              "paths: end load pose (from the path's start), duration, load mass"),
        Entry(f"{p}/training_faults", F, ("F", 2), ", s", "faulty training runs (FSJF and LJF "
              "at every joint each): path row (0-based), fault time"),
        Entry(p, F, (), "s", "a faulty training run stops this long after its fault",
              attr="fault_window", bound="> 0"),
        Entry(f"{p}/held_out_paths", F, ("H", 5), "m, m, rad, s, kg", "paths never trained on, "
              "replayed by the certificate (columns as training_paths)"),
        Entry(p, I, (), "", "hidden units of each MLP", attr="hidden", bound="> 0"),
        Entry(p, I, (), "", "RBF centres per class (k-means)", attr="centres_per_class",
              bound="> 0"),
        Entry(p, I, (), "", "seed of the training (splits, initial weights, noise)",
              attr="seed", bound=">= 0"),
        Entry(f"{g}/thresholds", F, (4,), "m+rad, m+rad, m/s+rad/s, m/s+rad/s",
              "γ_p1, γ_p2, γ_v1, γ_v2 (8.5, 8.7, 8.9, 8.8)", bound="> 0"),
        Entry(g, S, (), "", "SHA-256 of the training's configuration (equal keys: equal "
              "networks)", attr="training_key"),
        Entry(f"{g}/design_q", F, ("S", "n"), "rad", "design states of the thresholds: q"),
        Entry(f"{g}/design_qd", F, ("S", "n"), "rad/s", "design states of the thresholds: q̇"),
        *mlp,
        Entry(f"{g}/residual_scale", F, ("n",), "rad/s", "r_scale of the RBF input r / r_scale",
              bound="> 0"),
        Entry(f"{g}/rbf/centres", F, ("C", "2*n"), "", "RBF centres in [r / r_scale; ζ]"),
        Entry(f"{g}/rbf/widths", F, ("C",), "", "RBF widths", bound="> 0"),
        Entry(f"{g}/rbf/W", F, ("C", "nc"), "", "RBF output weights: FSJF 1..n, LJF 1..n, normal"),
        Entry(f"{g}/rbf/b", F, ("nc",), "", "RBF output biases"),
        Entry(f"{g}/rbf/validation_x", F, ("Vr", "2*n"), "", "held-out RBF inputs"),
        Entry(f"{g}/rbf/validation_labels", I, ("Vr",), "", "their classes"),
        Entry(f"{g}/rbf", I, (), "", "RBF training patterns", attr="train_size", bound="> 0"),
        Entry(f"{g}/rbf", I, (), "", "RBF validation patterns", attr="validation_size",
              bound="> 0"),
        Entry(f"{g}/rbf", F, (), "", "RBF validation error (1 − accuracy)",
              attr="validation_error", bound=">= 0")))


#: ``fdi_cooperative``'s optional reconfiguration after an isolated FSJF or LJF (Sects. 8.3,
#: 8.5, ``runtime.laws.fdi_reconfiguration``).
FDI_RECONFIGURATION = Part((
    Entry("problem/reconfiguration", S, (), "", "re-planning of Sect. 8.3: `cubic` (from the "
          "load's current velocity) or `brakes` (stop, hold, then from rest)", attr="strategy"),
    Entry("problem/reconfiguration", F, (), "s", "duration of the re-planned load path",
          attr="duration", bound="> 0"),
    Entry("problem/reconfiguration", F, (), "s", "`brakes`: time every brake holds before the "
          "re-planned path starts", attr="hold", bound="> 0"),
    Entry("problem/reconfiguration/target", F, (3,), "m, m, rad", "load pose the re-planned "
          "path ends at (after an LJF: its position, the orientation the locked arm allows)"),
    Entry("problem/reconfiguration/fsjf_free", B, ("ks",), "", "the squeeze component left "
          "uncontrolled after an FSJF (7.37)")), Present("problem/reconfiguration"))


def underactuated_lpv_parts() -> tuple[Part, ...]:
    """``underactuated_lpv`` (Sect. 5.3): a gridded LPV state-feedback design of the quasi-LPV
    model (5.5) per phase; every phase has m parameters (one name list) and the same M basis
    functions; ``/problem/published`` holds the book's X_i (Sect. 5.6.2) of the phases that give
    them, evaluated in (5.8) for the certificate's figures only."""
    g, pub = "problem/lmi", "problem/published"
    published = Part((
        Entry(f"{pub}/phases", I, ("K",), "", "the phases (indices into /problem/phases/names) "
              "that give the book's matrices", bound=">= 0"),
        Entry(f"{pub}/X", F, ("K", "M", "2*na", "2*na"), "", "the book's X_i of (5.9) for "
              "those phases"),
        Entry(f"{pub}/gamma", F, ("K",), "", "the book's γ at which (5.8) is evaluated; NaN: "
              "not given (the design's γ is used)", finite=False)), Present(pub))
    decay = Part((
        Entry("problem/synthesis/decay", F, (), "1/s", "α of the α-stability option: the LMIs "
              "(5.10) with 2αX added, frozen closed-loop eigenvalues' real parts ≤ −α",
              attr="rate", bound="> 0"),), Present("problem/synthesis/decay"))
    return (decay, *underactuated_parts((
        Entry(f"{g}/rho_names", S, ("m",), "", "scheduling parameter names, `q<j>` (q̃_j) or "
              "`qd<j>` (q̃̇_j) of a controlled joint j"),
        Entry(f"{g}/basis", S, ("M",), "", "basis functions φ_i(ρ) of X(ρ) (5.9), ρ in rad, rad/s"),
        Entry(f"{g}/rho", F, ("P", "G", "m"), "rad, rad/s", "each phase's solve grid"),
        Entry(f"{g}/rate_bounds", F, ("P", "m", "2"), "rad/s, rad/s²", "[lower, upper] of each ρ̇_i"),
        Entry(f"{g}/rho_states", I, ("P", "m"), "", "entry of x̃_c = [q̃_c; q̃̇_c] each ρ_i is",
              bound=">= 0"),
        Entry(f"{g}/reference", F, ("P", "n"), "rad", "q where Ā of (5.5) is frozen (plus ρ)"),
        Entry(f"{g}/velocity", F, ("P", "n"), "rad/s", "q̇ where Ā is frozen (plus ρ)"),
        Entry("problem/synthesis", F, (), "", "γ_design / γ_opt", attr="backoff", bound=">= 1"),
        Entry("problem/synthesis", F, (), "", "LMI strictness margin", attr="margin", bound="> 0"),
        Entry("problem/synthesis", I, (), "", "certificate grid refinement", attr="check_factor",
              bound=">= 2"),
        Entry("problem/synthesis", S, (), "", "LMI solver", attr="solver")), (
        Entry("solution/gamma", F, ("P",), "", "γ of each phase's design (after back-off)", bound="> 0"),
        Entry("solution/gamma_opt", F, ("P",), "", "the grid infimum of γ per phase", bound="> 0"),
        Entry("solution/X", F, ("P", "M", "2*na", "2*na"), "", "X_i of (5.9) per phase"),
        Entry("solution/state_scaling", F, ("P", "2*na"), "", "the balancing T of each design",
              bound="> 0"))), published)


LAYOUTS = {layout.kind: layout for layout in (
    Layout("hinf", (LTI_PLANT, GAMMA_SEARCH, *COMPUTED_TORQUE, LTI_SOLUTION, TORQUE_LIMIT)),
    Layout("h2", (LTI_PLANT, *COMPUTED_TORQUE, LTI_SOLUTION, TORQUE_LIMIT)),
    Layout("game_hinf", (*game_hinf_parts(), TORQUE_LIMIT)),
    Layout("game_mixed", (*game_mixed_parts(), TORQUE_LIMIT)),
    Layout("adaptive_hinf", (*adaptive_parts(), TORQUE_LIMIT)),
    Layout("neural_hinf", (*neural_parts(), TORQUE_LIMIT)),
    Layout("lpv_sf", (*lpv_parts(LPV_STACKS["lpv_sf"], "3.29"), TORQUE_LIMIT)),
    Layout("lpv_of", (*lpv_parts(LPV_STACKS["lpv_of"], "3.34"), LPV_OF_SOLUTION, LPV_HAT,
                      TORQUE_LIMIT)),
    Layout("underactuated_game", (*underactuated_game_parts(), TORQUE_LIMIT, NOMINAL)),
    Layout("mjls_h2", (*mjls_parts(disturbance=False, polytope=False), MJLS_ITERATION,
                       mjls_robot_part(), mjls_detector_part())),
    Layout("mjls_hinf", (*mjls_parts(disturbance=True, polytope=False), MJLS_ITERATION,
                         MJLS_HINF, MJLS_HINF_SEARCH, mjls_robot_part(), mjls_detector_part())),
    Layout("mjls_mixed", (*mjls_parts(disturbance=True, polytope=True), MJLS_MIXED,
                          mjls_robot_part(), mjls_detector_part())),
    Layout("mjls_of", (MJLS_OF, MJLS_OF_BALANCE, mjls_robot_part(), mjls_detector_part())),
    Layout("dlcc", DLCC),
    Layout("cooperative_hybrid", COOPERATIVE_HYBRID),
    Layout("fdi_cooperative", (*COOPERATIVE_HYBRID, fdi_part(), FDI_RECONFIGURATION)),
    Layout("underactuated_lpv", (*underactuated_lpv_parts(), TORQUE_LIMIT, NOMINAL)),
    Layout("cooperative_game", cooperative_game_parts()),
    Layout("cooperative_lpv", cooperative_lpv_parts()),
    Layout("cooperative_neural", cooperative_neural_parts()),
    Layout("underactuated_adaptive", (*underactuated_adaptive_parts(), TORQUE_LIMIT)),
    Layout("underactuated_neural", (*underactuated_neural_parts(), TORQUE_LIMIT)))}
