"""rotor_db: parametric state-space reduced-order models (identify, store, query).

Pure mathematics: it knows nothing about helicopters and imports nothing from ``sim``.

Model (Gori et al. 2014, Eqs. 1 and 3): ``H(s; p) = A2(p) s^2 + A1(p) s + A0(p) + C(p) (sI - A(p))^-1 B``
with A block-diagonal (real poles, 2x2 pairs), B fixed and block-diagonal by input (each input its own copy
of its group's poles), ``sigma(p) = -exp(beta(p))`` and every coefficient a tensor b-spline in p.

Public API
----------
* :mod:`rotor_db.bspline` — ``clamped_knots``, ``make_tensor_basis``, ``tensor_design``, ``basis_matrix``
  (+ jitted ``find_span``/``basis_funs``/``basis_funs_ders``), ``second_difference_penalty``.
* :mod:`rotor_db.model` — ``ModelStructure`` (pole groups, orders, terms), ``ModelCoefficients``,
  ``evaluate_matrices``, ``frequency_response``, ``poles_at``.
* :mod:`rotor_db.fit` — ``FRFData``, ``FitConfig``, ``fit_global`` (VarPro), ``fit_sequential`` (baselines),
  ``vector_fit``, ``track_poles``, ``select_order``.
* :mod:`rotor_db.frf` — ``window_length``, ``design_multisine``, ``extract_frf``, ``linearity_check``.
* :mod:`rotor_db.metrics` — ``cifer_cost``, ``relative_error``, ``max_error``, ``pole_locus_smoothness``.
* :mod:`rotor_db.store` — ``RotorDatabase`` (``save``/``load``/``matrices``/``frequency_response``/``poles``).
* :mod:`rotor_db.query` — ``make_query`` -> (``QueryModel``, ``QueryWork``); jitted ``query``, ``step``,
  ``output``, ``query_and_step``, ``simulate``; ``status_message``.
* :mod:`rotor_db.export` — ``to_statespace`` (python-control), ``to_mat`` (MATLAB).
* :mod:`rotor_db.synthetic` — ``SyntheticSystem`` (tests and benchmarks).
"""
