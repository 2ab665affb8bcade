"""rotor_db: parametric state-space reduced-order models (identify, store, query).

Pure mathematics: it knows nothing about helicopters and imports nothing from ``sim``.
"""
