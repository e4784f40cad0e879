"""The Python face of the Rust core: vehicles, poses and the one pose check, static and dynamic
simulations, exact sensitivities (`sim`), and the identifiability analysis built on them
(`sensitivity`)."""
