"""Named numerical tolerances, in one place; every certificate prints them.

Every number that can change a verdict or a bound lives here: decision thresholds,
relative allowances for rounding, quadrature and search budgets, solver settings.
Each is handed down by the ``tol`` argument of the function that uses it, so a
certificate computed with ``certify(..., tol=Tolerances(...))`` is computed with
exactly the values it prints.  What stays in the code is arithmetic: pi, the 2 of
2 alpha, multiples of the machine epsilon in rounding-error bounds.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TypeAlias

__all__ = ["Tolerances", "DEFAULT_TOLERANCES", "ToleranceValue"]

ToleranceValue: TypeAlias = float | int | tuple[float, ...]
"""The type of one tolerance: a threshold, a budget (int) or a list of fractions."""


@dataclass(frozen=True)
class Tolerances:
    """Tolerances used by checks, bounds and solvers (defaults in parentheses).

    Attributes
    ----------
    eig_real
        An eigenvalue with Re >= -eig_real counts as in the closed right half-plane (1e-9).
    rank_rel
        A matrix M is rank deficient when sigma_min(M) <= rank_rel * max(1, ||M||) (1e-8);
        also the rank test confirming an invariant zero of a tall system.
    equilibrium_rounding
        An equilibrium residual at rounding level, <= equilibrium_rounding * n * eps
        * (1 + sum of the magnitudes of the terms of that row), n the loop's size, is no
        force (64).
    equilibrium_offset_rel
        A residual above that but <= equilibrium_offset_rel * (1 + the same magnitudes) is
        the rounding of set points computed in double precision: accepted, and carried by
        every bound as a constant disturbance; a larger one fails the check (1e-10).
    equilibrium_offset_rate
        ... carried by the ISS LMI's solutions at the decay rate (1 - eta) lambda, the
        offset r adding lambda_max(P) |r|^2 / (eta lambda) to the dissipation, eta the
        share that minimises the settled level but at most this (1e-6).
    ratio_rel
        Amplitude/threshold ratios are equal when they agree to this relative tolerance (1e-12).
    lmi_margin
        The LMI is solved with M <= -lmi_margin * I (scaled problem) so that the
        returned point can be verified strictly (1e-6).
    lmi_verify
        Re-verification: max eig of the LMI matrix must be <= -lmi_verify * ||M||
        (covers rounding in forming M and in eigvalsh) (1e-12).
    placement_rel
        Designed closed-loop poles must match the requested ones to this relative error (1e-6).
    quad_rel
        Relative accuracy of L1-norm integrals; the quadrature's error estimate and a
        tail bound are added to every integral, so bounds stay upper bounds (1e-9).
    lipschitz_rel
        A declared Lipschitz constant L is proven when the interval enclosure of
        sup |phi'| is <= L (1 + lipschitz_rel) (covers outward rounding only) (1e-12).

    Rounding allowances: a computed constant is multiplied by (1 + inflate_*) (a rate
    by (1 - inflate_*)) so that it stays a bound despite the rounding of its computation.

    inflate_closed_form
        Closed formulas of a few operations: the exact bound of a normal matrix, the
        integral of a 1 x 1 mode, sinusoidal steady-state amplitudes and their transient,
        the fallback envelope ||C|| kappa (1e-12).
    inflate_eig
        Constants read off eigenvalues of a computed matrix: kappa and sigma of a shifted
        Lyapunov bound, ||C P^-1 C'|| and lambda_max(P) of an LMI solution, the LTI
        envelope constant c (1e-10).
    inflate_accumulated
        Quantities accumulated over many operations: norms of propagated matrix powers
        (semigroup bound; there an allowance, not a proven bound on the product error,
        THEORY 4.3), sums over the pieces of a spectral split and its coupling
        correction, the closed-form series of a lightly damped pair (1e-9).
    inflate_split
        Computed 2-norms of the residual and of the couplings of a spectral split, whose
        SVD is accurate only relative to the (much larger) matrices they come from (1e-6).

    Structural checks and design.

    eig_same_rel
        PBH test: eigenvalues within eig_same_rel * max(1, ||[A, M]||) are one mode,
        tested once (1e-12).
    zero_finite_max
        A generalised eigenvalue of the Rosenbrock pencil larger than this in modulus is
        infinite (not an invariant zero) (1e12).
    zero_match_rel
        Tall systems: zeros of two random square-downs are the same zero when they agree
        to this relative distance (1e-6).
    pencil_generic_points
        Number of random points at which the Rosenbrock pencil is tested for normal rank
        deficiency (3).
    display_zero_rel
        Eigenvalue/zero display: parts below display_zero_rel * max(1, |z|) are shown as
        0 (text only) (1e-12).
    structure_rtol, structure_atol
        The small-gain test of THEORY 3.8 applies when C_f = I (to structure_atol) and
        B_f = -A_f (to structure_rtol, structure_atol) (1e-12, 1e-14).
    gain_ratio_max
        Largest accepted ||B K|| / (||A|| + max|pole|) of a pole placement (1e3).
    pole_round_decimals
        Requested poles are compared at this many decimals to count multiplicities (12).

    ISS LMI (cvxpy) and the decay-rate search.

    lmi_regularisation
        Weight of lambda_max(P) in the LMI objective (keeps the optimal set bounded) (1e-4).
    lmi_search_grid
        Points of the log-spaced decay-rate grid (8).
    lmi_search_refine
        Golden-section steps around the best verified grid point (5).
    lmi_search_lo, lmi_search_hi
        The grid spans [lmi_search_lo, lmi_search_hi] * lambda_max (0.01, 0.97).
    lmi_search_below
        Below the first grid point the bracket starts at lmi_search_below times it (0.5).
    lmi_search_above, lmi_search_cap
        Beyond the last grid point the bracket ends at min(lmi_search_cap * lambda_max,
        lmi_search_above * that point) (1.02, 0.995).
    lmi_tight_max_iter, lmi_tight_tol, lmi_tight_static_reg
        Second solver attempt: Clarabel with max_iter, tol_gap_abs = tol_gap_rel =
        tol_feas, static_regularization_constant (400, 1e-10, 1e-7).
    lmi_scs_eps, lmi_scs_max_iters
        Third solver attempt: SCS with eps_abs = eps_rel and max_iters (1e-9, 50000).
    invariance_rel
        Relative margin by which level sets must lie strictly inside a region (1e-9).
    invariance_solves
        Largest number of decay rates at which the LMI is re-solved for region
        invariance (6).
    envelope_fractions
        LTI envelope: the fractions f of the decay margin alpha at which shifted
        Lyapunov equations are tried, sigma = f alpha ((0.2, 0.35, 0.5, 0.65, 0.8, 0.9)).

    Exponential bounds and L1 integrals of kernels (certify/kernels.py).

    normal_rel
        A is normal (||exp(At)|| = exp(-alpha t) exactly) when ||AA' - A'A||_F <=
        normal_rel * max(1, ||A||_F)^2 (1e-13).
    lyapunov_fractions
        Fractions f of alpha at which shifted Lyapunov bounds of ||exp(At)|| are tried
        ((0.25, 0.5, 0.75)).
    semigroup_horizon
        Semigroup bound: grid of [0, semigroup_horizon / alpha] (40).
    semigroup_min_points, semigroup_max_points
        ... with at least semigroup_min_points steps (step horizon / min_points when the
        logarithmic norm mu_2(A) <= 0) and at most semigroup_max_points (1000, 20000).
    semigroup_step_lognorm
        ... and a step <= semigroup_step_lognorm / mu_2(A) otherwise (0.05).
    semigroup_block, semigroup_candidates
        Powers are propagated semigroup_block at a time; about semigroup_candidates
        (c, sigma) candidates are kept per block (256, 16).
    semigroup_fine_points, semigroup_local_points
        When the step is capped (mu_2(A) h > semigroup_step_lognorm, a strongly
        non-normal A), the rows C exp(A s) are also evaluated at up to
        semigroup_fine_points points in all (sub-steps of each grid interval), and
        sup_{0 <= s <= h'} ||exp(A s)|| over one sub-step h' is bounded on a grid of at
        most semigroup_local_points points (THEORY 4.3) (262144, 4096).
    kernel_stiff_ratio
        A kernel with ||A|| / alpha above this is split on its spectrum (2000).
    kernel_max_steps
        Largest number of grid steps of one kernel integral before it is refused (2e7).
    kernel_horizon
        Predicted integration horizon, in units of 1 / alpha, used to estimate the grid
        size of a kernel integral (refusal and split decisions) (40).
    kernel_spectral_split_div
        ||C exp(As) B|| integrals are split when the trapezoid grid would need more than
        kernel_max_steps / kernel_spectral_split_div steps (20).
    kernel_head_steps, kernel_head_rates
        A split kernel is integrated whole on [0, S], S = min(kernel_head_rates / the
        second slowest rate, kernel_head_steps grid steps) (200000, 30).
    kernel_split_gap
        Two eigenvalue groups are split when their decay rates differ by this factor (4).
    kernel_split_cond
        A spectral split whose transformation is worse conditioned is not used (1e8).
    kernel_split_delta_max
        A split with ||I - W V|| >= this is not invertible to working accuracy (0.5).
    norm_floor
        ||A|| is taken as at least norm_floor when a grid step is derived from it (1e-12).
    quad_step
        Trapezoid rule (norm integrals): step quad_step * min(1, 1 / ||A||) (1e-3).
    quad_block
        ... advanced quad_block steps at a time (the tail test runs per block) (512).
    quad_tail
        An integral stops once its tail bound is <= quad_rel * quad_tail times the
        integral so far (1e-3).
    exact_step
        Sign-exact integration (L1 parts): step exact_step / ||A|| (0.05).
    exact_block
        ... advanced exact_block steps at a time (the tail test runs per block) (256).
    exact_taylor_order
        Order of the Taylor bound of |K'| that decides whether an interval may hold a
        sign change (6).
    exact_max_depth
        Largest number of bisections of an interval that may hold a sign change (40).
    exact_negligible_rel, exact_negligible_floor
        An ambiguous interval is no longer bisected once its |K| integral is below
        exact_negligible_rel * its width * the kernel's scale, the peak on the first block
        or exact_negligible_floor * ||C|| ||B|| (1e-10, 1e-3).

    Bound quality (the ``bound_quality`` check, THEORY 4.4): a sound bound is marked
    vacuous when it is far beyond anything a user could act on.

    vacuous_envelope_gain
        The envelope family's smallest transient constant min_k c_k (|x_p(t)| <=
        c_k exp(-sigma_k t)|X0| + b_k) above this (1e6).
    vacuous_ultimate_ratio
        The ultimate bound above this multiple of the largest initial deviation
        |X0|max of the spec (1e3).
    vacuous_spike_rate
        A certified maximum spike rate per neuron above this, in spikes per second (1e6).
    vacuous_dwell_time
        A certified dwell time from t = 0 below this, in seconds (1e-9).
    vacuous_loose_ratio
        Naming the cause: an envelope constant above this multiple of the largest
        ||C_xp exp(At)|| measured on a grid is the bound method's loss, not the loop's
        own transient (10).
    quality_peak_points, quality_peak_span
        That grid: quality_peak_points times over [0, quality_peak_span / alpha]
        (2000, 20).
    quality_conditioning
        Naming the cause: the closed loop is called ill-conditioned (its eigenvector
        condition number is named) above this (1e3).

    Signals and nonlinearities.

    signal_refute_horizon, signal_refute_samples
        A declared signal bound that interval arithmetic cannot prove is sampled at
        signal_refute_samples points of [0, signal_refute_horizon] to refute it (text
        of the warning only) (100, 2001).
    lipschitz_depth
        Largest bisection depth of the interval proof of sup |phi'| on a region (14).
    lipschitz_samples
        Samples of |phi'| that can refute a declared Lipschitz constant (20001).
    lipschitz_sample_span
        ... on the region, an infinite end replaced by -+lipschitz_sample_span (100).
    """

    eig_real: float = 1e-9
    rank_rel: float = 1e-8
    equilibrium_rounding: float = 64.0
    equilibrium_offset_rel: float = 1e-10
    equilibrium_offset_rate: float = 1e-6
    ratio_rel: float = 1e-12
    lmi_margin: float = 1e-6
    lmi_verify: float = 1e-12
    placement_rel: float = 1e-6
    quad_rel: float = 1e-9
    lipschitz_rel: float = 1e-12
    # rounding allowances
    inflate_closed_form: float = 1e-12
    inflate_eig: float = 1e-10
    inflate_accumulated: float = 1e-9
    inflate_split: float = 1e-6
    # structural checks and design
    eig_same_rel: float = 1e-12
    zero_finite_max: float = 1e12
    zero_match_rel: float = 1e-6
    pencil_generic_points: int = 3
    display_zero_rel: float = 1e-12
    structure_rtol: float = 1e-12
    structure_atol: float = 1e-14
    gain_ratio_max: float = 1e3
    pole_round_decimals: int = 12
    # ISS LMI and decay-rate search
    lmi_regularisation: float = 1e-4
    lmi_search_grid: int = 8
    lmi_search_refine: int = 5
    lmi_search_lo: float = 0.01
    lmi_search_hi: float = 0.97
    lmi_search_below: float = 0.5
    lmi_search_above: float = 1.02
    lmi_search_cap: float = 0.995
    lmi_tight_max_iter: int = 400
    lmi_tight_tol: float = 1e-10
    lmi_tight_static_reg: float = 1e-7
    lmi_scs_eps: float = 1e-9
    lmi_scs_max_iters: int = 50_000
    invariance_rel: float = 1e-9
    invariance_solves: int = 6
    envelope_fractions: tuple[float, ...] = (0.2, 0.35, 0.5, 0.65, 0.8, 0.9)
    # kernels
    normal_rel: float = 1e-13
    lyapunov_fractions: tuple[float, ...] = (0.25, 0.5, 0.75)
    semigroup_horizon: float = 40.0
    semigroup_min_points: int = 1000
    semigroup_max_points: int = 20_000
    semigroup_step_lognorm: float = 0.05
    semigroup_block: int = 256
    semigroup_candidates: int = 16
    semigroup_fine_points: int = 262_144
    semigroup_local_points: int = 4096
    kernel_stiff_ratio: float = 2000.0
    kernel_max_steps: int = 20_000_000
    kernel_horizon: float = 40.0
    kernel_spectral_split_div: int = 20
    kernel_head_steps: int = 200_000
    kernel_head_rates: float = 30.0
    kernel_split_gap: float = 4.0
    kernel_split_cond: float = 1e8
    kernel_split_delta_max: float = 0.5
    norm_floor: float = 1e-12
    quad_step: float = 1e-3
    quad_block: int = 512
    quad_tail: float = 1e-3
    exact_step: float = 0.05
    exact_block: int = 256
    exact_taylor_order: int = 6
    exact_max_depth: int = 40
    exact_negligible_rel: float = 1e-10
    exact_negligible_floor: float = 1e-3
    # bound quality
    vacuous_envelope_gain: float = 1e6
    vacuous_ultimate_ratio: float = 1e3
    vacuous_spike_rate: float = 1e6
    vacuous_dwell_time: float = 1e-9
    vacuous_loose_ratio: float = 10.0
    quality_peak_points: int = 2000
    quality_peak_span: float = 20.0
    quality_conditioning: float = 1e3
    # signals and nonlinearities
    signal_refute_horizon: float = 100.0
    signal_refute_samples: int = 2001
    lipschitz_depth: int = 14
    lipschitz_samples: int = 20001
    lipschitz_sample_span: float = 100.0

    def as_dict(self) -> dict[str, ToleranceValue]:
        """Every field and its value (tuples stay tuples; JSON turns them into lists)."""
        return asdict(self)


DEFAULT_TOLERANCES = Tolerances()
