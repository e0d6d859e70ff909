"""Co-simulation: the `Slave` contract, the FMU adapter, the master, scenarios (TOML/SSP), signals.

Modules: `slave` (Slave), `fmu_slave` (FMUSlave), `master` (Master, Program), `fastpath` (compiled loop),
`scenario` (load_scenario), `ssp` (export_ssp, import_ssp), `runner` (run_scenario), `signals`, `registry`,
`results` (Results, CSVWriter, read_results_csv), `linear` (DiscreteLinearSlave, linear_loop_reference),
`testfmu` (build_dlti_fmu). Imports are left to the modules so that importing the package stays cheap.
"""
