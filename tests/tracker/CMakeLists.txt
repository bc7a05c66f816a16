# Tracker suites (face model, fitter, regressor, runtime).
add_subdirectory(model)  # face model + fitter (issue 3)
