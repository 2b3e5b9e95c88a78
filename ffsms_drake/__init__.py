"""ffsms-drake: free-floating space manipulator simulation and MPC on Drake."""

__version__ = "0.1.0"
