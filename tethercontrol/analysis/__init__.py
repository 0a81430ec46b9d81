"""The analysis layer: what is computed from a model without simulating it.

``equilibrium`` (the stationkeeping equilibrium), ``linear`` (the Eq. (31) state-space model),
``modal`` and ``mode_kinds`` (eigen-analysis and the kind of each mode), ``sensitivity`` (derivatives
of the equilibrium and the modes in the parameters), ``flowmap``, ``periodic`` and ``floquet``
(periodic orbits on elliptic orbits and their multipliers), ``sensors`` and ``observation``
(measured outputs and what they see), ``actuation`` (a state feedback through its actuators'
lags), ``plotting`` (the figures of every result's ``plot()``).

The package itself imports nothing, so that loading the equilibrium does not load python-control,
scipy's sparse solvers or matplotlib; ``import tethercontrol as tc`` gives the public names.
"""
