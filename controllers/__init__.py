"""Controllers for tethercontrol plants: everything that decides an input (LQR, tension laws, MPC,
optimal deployment). Each acts through ``tethercontrol.simulate(..., controller=...)``."""
