"""The planning layer: the kinematic optimal-control engine that ``controllers.deployment``
(``optimal_deployment``) and ``controllers.transfer`` (``optimal_transfer``) share: the OCP model
(``ocp_model``), its transcription and solve (``transcription``: :class:`OcpOptions`,
:func:`solve_ocp`) and the solution and its error (``solution``). It sits on the controllers' floor
(its limits are ``controllers.Limits``).
"""
