# firmware: facetd (the real-time loop, configuration, sinks) and the update engine (DESIGN §1, §7).
