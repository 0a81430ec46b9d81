"""The catalogue of closed-loop cases: the paper's and the project's scenarios that examples,
regression baselines, tests and sweeps run. ``circular`` holds the cases on circular orbits (TECS
stationkeeping under LQR and MPC, retrieval, the elevator's transfer, optimal deployment replays),
``elliptic`` those of periodic LQR on elliptic orbits.
"""
