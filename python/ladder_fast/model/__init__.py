"""The Python face of the Rust core: vehicles, poses and the one pose check, static and dynamic
simulations, exact sensitivities (`sim`); a recording's poses or one pose through the model, as
`simulate` runs them (`replay`); the identifiability analysis built on them (`sensitivity`)."""
