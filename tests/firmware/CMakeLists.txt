# Firmware suites (facetd loop, config, update engine).
