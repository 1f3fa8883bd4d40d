"""The scan: the plan, the executor and its strategies, the stabilisation gate, the devices
and their registry, port locks, the darkroom's light control, and the simulated rig's composition."""
