"""Drivers: the ``Robot`` protocol on real arms (``ur``: UR e-Series over RTDE)."""
