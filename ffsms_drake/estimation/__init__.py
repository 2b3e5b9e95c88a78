"""State estimation for the FFSMS (issue #19): EKF, UKF and their consistency tests, on the
discrete-time model of ``ffsms_drake.model.discrete_model`` (shared with the nonlinear MPC)."""
