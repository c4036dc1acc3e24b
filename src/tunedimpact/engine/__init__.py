"""The engine: exact free flight, the certified crossing search and the event loop.

:mod:`~tunedimpact.engine.flight` flies a :class:`~tunedimpact.structures.LinearSystem` in
closed form and finds the first stop crossing with a guarantee;
:mod:`~tunedimpact.engine.simulate` runs impacts, chatter, sticking and release on top of it
and gives the impact map. Both are numba kernels over named records; the engine knows only the
compiled system, never an analysis.
"""
