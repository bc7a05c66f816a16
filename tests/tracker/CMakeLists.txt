# Tracker suites (face model, fitter, regressor, runtime).
