"""The servo-hydraulic actuator plant: one CasADi model (`model`), parameter sets as data (`params`,
``models/actuator/*.json``) and the FMU builder (`build.build_actuator_fmu`)."""
