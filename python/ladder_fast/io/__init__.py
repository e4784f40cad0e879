"""Data in and out: recordings (`recording`), vehicle files and bundled data (`vehicles`), the
sensor model (`sensors`), the periodic approximations of sweeps (`preprocess`) and safe file
writing and bounded reading (`io_safe`)."""
