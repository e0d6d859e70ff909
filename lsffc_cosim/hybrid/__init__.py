"""Virtual real-time hybrid simulation on the vRTHS benchmark.

Modules: `model` (MDOF structures from JSON), `partition` (numerical / physical split), `integrators` (explicit
Newmark, CR, alpha-OS, exact ZOH), `structure` (`StructureSlave`), `structure_fmu` (the same as a CasADi FMU),
`excitation` (records and signals), `physical` (sensors, converters, force delay), `rig` (plant FMU and its
perturbations), `feedforward` (LS-SVM training on the rig, controller slaves), `scenario` (the loop through the
master), `criteria` (J1-J9), `robustness` (trials), `report`, `run` (`run_hybrid`), `crosscheck` (independent
numpy loop, reference for tests and benchmarks only).
"""
