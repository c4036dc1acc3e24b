"""Studies: TOML specs, chunked resumable Zarr stores and their executors.

An analysis is run by name from the registry :data:`~tunedimpact.studies.study.ANALYSES`; the
analyses register themselves (:mod:`tunedimpact.analysis.registry`), so this folder imports
nothing from :mod:`tunedimpact.analysis`.
"""
